// Points of an image grouped by column: a counting sort, cheaper than a vector per column.
#pragma once

#include <vector>

namespace lasersnap {

// Rows by column: column u holds row[first[u] .. first[u + 1]), in the order they were given.
struct RowsByColumn {
  std::vector<float> row;
  std::vector<int> first;
  int width() const { return static_cast<int>(first.size()) - 1; }

  // Columns 0 .. width - 1. each(fn) must call fn(u, v) for every point, u in [0, width), and
  // the same points in the same order both times it is called.
  template <typename Each>
  static RowsByColumn Build(int width, Each&& each) {
    RowsByColumn c;
    c.first.assign(static_cast<size_t>(width) + 1, 0);
    each([&](int u, float) { ++c.first[u + 1]; });
    for (size_t u = 1; u < c.first.size(); ++u) c.first[u] += c.first[u - 1];
    c.row.resize(c.first.back());
    std::vector<int> next(c.first.begin(), c.first.end() - 1);
    each([&](int u, float v) { c.row[next[u]++] = v; });
    return c;
  }
};

}  // namespace lasersnap
