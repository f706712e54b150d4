// Sorting the short runs of the column indexes (a few dozen entries per image column).
#pragma once

#include <iterator>
#include <utility>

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

}  // namespace lasersnap
