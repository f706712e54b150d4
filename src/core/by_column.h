// Values of an image's points grouped by column: a counting sort, cheaper than a vector per
// column.
#pragma once

#include <vector>

namespace lasersnap {

// Column u holds items[first[u] .. first[u + 1]), in the order they were given.
template <typename T>
struct ByColumn {
  std::vector<T> items;
  std::vector<int> first;
  int width() const { return static_cast<int>(first.size()) - 1; }

  // Columns 0 .. width - 1. each(fn) must call fn(u, item) for every point, u in [0, width),
  // and the same points in the same order both times it is called.
  template <typename Each>
  static ByColumn Build(int width, Each&& each) {
    ByColumn c;
    c.first.assign(static_cast<size_t>(width) + 1, 0);
    each([&](int u, const T&) { ++c.first[u + 1]; });
    for (size_t u = 1; u < c.first.size(); ++u) c.first[u] += c.first[u - 1];
    c.items.resize(c.first.back());
    std::vector<int> next(c.first.begin(), c.first.end() - 1);
    each([&](int u, const T& item) { c.items[next[u]++] = item; });
    return c;
  }
};

// Sub-pixel rows by column.
using RowsByColumn = ByColumn<float>;

}  // namespace lasersnap
