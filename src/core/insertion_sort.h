// Sorting the short runs of the column indexes (a few dozen entries per image column).
#pragma once

#include <algorithm>
#include <iterator>
#include <utility>
#include <vector>

namespace lasersnap {

// Sorts [first, last) by less, keeping equal elements in order. For the few dozen entries of a
// column it takes about a third less time than std::sort.
template <typename It, typename Less>
void InsertionSort(It first, It last, Less less) {
  if (first == last) return;
  for (It it = std::next(first); it != last; ++it) {
    auto e = std::move(*it);
    It j = it;
    for (; j != first && less(e, *std::prev(j)); --j) *j = std::move(*std::prev(j));
    *j = std::move(e);
  }
}

// The indices of the non-empty segments, in the order of their first peaks' rows (ties by
// index). A column index filled from the segments in this order comes nearly sorted, and its
// insertion sort is about a pass; in the segments' own order (by first column) it is not.
template <typename Segments>
std::vector<int> InFirstRowOrder(const Segments& segments) {
  std::vector<std::pair<float, int>> by_row;
  by_row.reserve(segments.size());
  for (size_t i = 0; i < segments.size(); ++i) {
    if (!segments[i].peaks.empty()) by_row.emplace_back(segments[i].peaks.front().v, static_cast<int>(i));
  }
  std::sort(by_row.begin(), by_row.end());
  std::vector<int> order;
  order.reserve(by_row.size());
  for (const auto& [row, i] : by_row) order.push_back(i);
  return order;
}

}  // namespace lasersnap
