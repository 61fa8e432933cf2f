// Internal: sorting items keyed by a small integer (a vertex id) first.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace amrg::internal {

// Sorts items by (lo(x), then less) with a counting pass on lo ∈ [0, n) and
// tiny per-bucket sorts: linear in practice, where one std::sort over all of
// a mesh's edges was a fifth of μ's time and a quarter of the Reeb graph's.
// `less` must order items of one bucket totally for the result to be fixed.
template <typename T, typename Lo, typename Less>
void BucketSort(std::vector<T>& items, size_t n, Lo lo, Less less) {
  std::vector<uint32_t> start(n + 1, 0);
  for (const T& x : items) ++start[lo(x) + 1];
  for (size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  std::vector<uint32_t> cursor(start.begin(), start.end() - 1);
  std::vector<T> out(items.size());
  for (const T& x : items) out[cursor[lo(x)]++] = x;
  for (size_t i = 0; i < n; ++i)
    if (start[i + 1] - start[i] > 1) std::sort(out.begin() + start[i], out.begin() + start[i + 1], less);
  items.swap(out);
}

}  // namespace amrg::internal
