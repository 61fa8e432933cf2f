// Stage 5a: topology matching of two aMRGs, coarse to fine, terminals first,
// labels propagated along branches. See include/amrg/matching.h.
#include "amrg/matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <tuple>
#include <utility>

namespace amrg {

namespace {

constexpr double kForbidden = 1e30;

bool IsTerminal(const ReebGraph& g, int r, const ReebNode& n) {
  if (r == g.levels) return n.up_e != 0 || n.down_e != 0;
  return n.neighbors.size() <= 1;
}

double Anisotropy(const ReebNode& n) {
  if (n.extent[0] <= 0) return 0.0;
  return std::clamp(1.0 - n.extent[1] / n.extent[0], 0.0, 1.0);
}

// Per level, the predicted positions of a's nodes: the finest given, coarser
// ones moved by the area-weighted displacement of their children.
std::vector<std::vector<Vec3>> PredictLevels(const ReebGraph& a, const std::vector<Vec3>& predicted) {
  const int R = a.levels;
  std::vector<std::vector<Vec3>> out(R + 1);
  const auto& fine = a.level[R].nodes;
  out[R].resize(fine.size());
  for (size_t i = 0; i < fine.size(); ++i)
    out[R][i] = predicted.size() == fine.size() ? predicted[i] : fine[i].position;
  for (int r = R - 1; r >= 0; --r) {
    const auto& nodes = a.level[r].nodes;
    out[r].resize(nodes.size());
    for (size_t i = 0; i < nodes.size(); ++i) {
      Vec3 disp = Vec3::Zero();
      double area = 0;
      for (int c : nodes[i].children) {
        const double w = std::max(a.level[r + 1].nodes[c].area, 1e-12);
        disp += w * (out[r + 1][c] - a.level[r + 1].nodes[c].position);
        area += w;
      }
      out[r][i] = nodes[i].position + (area > 0 ? Vec3(disp / area) : Vec3::Zero());
    }
  }
  return out;
}

double LengthScale(const ReebGraph& b) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const ReebNode& n : b.finest().nodes) lo = lo.cwiseMin(n.position), hi = hi.cwiseMax(n.position);
  const double d = b.finest().nodes.empty() ? 0.0 : (hi - lo).norm();
  return d > 1e-12 ? d : 1.0;
}

struct CostTerms {
  double position = 0, other = 0;
};

CostTerms PairCost(const ReebGraph& a, const ReebGraph& b, int r, int ia, int ib, const Vec3& pa,
                   double length, const MatchOptions& o) {
  const ReebNode& na = a.level[r].nodes[ia];
  const ReebNode& nb = b.level[r].nodes[ib];
  CostTerms c;
  c.position = o.w_position * (pa - nb.position).norm() / (o.position_sigma * length);
  const double width = 1.0 / static_cast<double>(1 << r);
  double other = 0;
  other += o.w_area * std::abs(na.area - nb.area) / std::max({na.area, nb.area, 1e-12});
  other += o.w_mu * (std::abs(na.mu_min - nb.mu_min) + std::abs(na.mu_max - nb.mu_max)) / (2 * width);
  other += o.w_axes * (1.0 - std::abs(na.axes.col(0).dot(nb.axes.col(0)))) *
           std::min(Anisotropy(na), Anisotropy(nb));
  if (a.has_color && b.has_color) other += o.w_color * (na.color - nb.color).norm();
  const int dt = std::abs(na.up_n - nb.up_n) + std::abs(na.down_n - nb.down_n) + std::abs(na.up_e - nb.up_e) +
                 std::abs(na.down_e - nb.down_e);
  const int sa = na.up_n + na.down_n + na.up_e + na.down_e, sb = nb.up_n + nb.down_n + nb.up_e + nb.down_e;
  other += o.w_topology * dt / static_cast<double>(std::max({1, sa, sb}));
  c.other = other;
  return c;
}

// The state of one level's matching.
class LevelMatcher {
 public:
  LevelMatcher(const ReebGraph& a, const ReebGraph& b, int r, const std::vector<Vec3>& pred, double length,
               const LevelMatch* parent, const MatchOptions& o)
      : a_(a), b_(b), r_(r), na_(static_cast<int>(a.level[r].nodes.size())),
        nb_(static_cast<int>(b.level[r].nodes.size())), o_(o) {
    cost_.assign(static_cast<size_t>(na_) * nb_, kForbidden);
    multi_cost_.assign(static_cast<size_t>(na_) * nb_, kForbidden);
    const auto& an = a.level[r].nodes;
    const auto& bn = b.level[r].nodes;
    for (int i = 0; i < na_; ++i) {
      const std::vector<int>* parent_matches = nullptr;
      if (parent && an[i].parent >= 0 && !parent->a_to_b[an[i].parent].empty())
        parent_matches = &parent->a_to_b[an[i].parent];
      for (int j = 0; j < nb_; ++j) {
        if ((pred[i] - bn[j].position).norm() > o.position_gate * length) continue;
        if (parent_matches && std::find(parent_matches->begin(), parent_matches->end(), bn[j].parent) ==
                                  parent_matches->end())
          continue;
        const CostTerms c = PairCost(a, b, r, i, j, pred[i], length, o);
        // Step 5 ignores the interval window: a topology change moves μ.
        multi_cost_[Index(i, j)] = c.position + o.multi_other_scale * c.other;
        if (std::abs(an[i].interval - bn[j].interval) > o.max_interval_shift) continue;
        cost_[Index(i, j)] = c.position + c.other;
      }
    }
    result_.a_to_b.assign(na_, {});
    result_.b_to_a.assign(nb_, {});
    result_.a_partner.assign(na_, -1);
    result_.b_partner.assign(nb_, -1);
  }

  LevelMatch Run() {
    // 2. Terminals first.
    std::vector<int> ta, tb;
    for (int i = 0; i < na_; ++i)
      if (IsTerminal(a_, r_, a_.level[r_].nodes[i])) ta.push_back(i);
    for (int j = 0; j < nb_; ++j)
      if (IsTerminal(b_, r_, b_.level[r_].nodes[j])) tb.push_back(j);
    AssignSubset(ta, tb, MatchKind::kTerminal);
    // 3. Propagate labels from every pair made so far, cheapest first.
    Propagate();
    // 4. The rest by one optimal assignment, then propagate from the new pairs.
    std::vector<int> fa, fb;
    for (int i = 0; i < na_; ++i)
      if (result_.a_partner[i] < 0) fa.push_back(i);
    for (int j = 0; j < nb_; ++j)
      if (result_.b_partner[j] < 0) fb.push_back(j);
    AssignSubset(fa, fb, MatchKind::kAssigned);
    Propagate();
    // 5. Many-to-one, then one-to-many.
    for (int i = 0; i < na_; ++i) {
      if (result_.a_partner[i] >= 0) continue;
      int best = -1;
      double best_cost = o_.multi_gate;
      for (int j = 0; j < nb_; ++j)
        if (multi_cost_[Index(i, j)] < best_cost) best_cost = multi_cost_[Index(i, j)], best = j;
      if (best >= 0) Add(i, best, best_cost, MatchKind::kManyToOne);
    }
    for (int j = 0; j < nb_; ++j) {
      if (!result_.b_to_a[j].empty()) continue;
      int best = -1;
      double best_cost = o_.multi_gate;
      for (int i = 0; i < na_; ++i)
        if (multi_cost_[Index(i, j)] < best_cost) best_cost = multi_cost_[Index(i, j)], best = i;
      if (best >= 0) Add(best, j, best_cost, MatchKind::kOneToMany);
    }
    for (auto& list : result_.a_to_b) std::sort(list.begin(), list.end());
    for (auto& list : result_.b_to_a) std::sort(list.begin(), list.end());
    return std::move(result_);
  }

 private:
  size_t Index(int i, int j) const { return static_cast<size_t>(i) * nb_ + j; }

  void Add(int i, int j, double cost, MatchKind kind) {
    result_.pairs.push_back({i, j, cost, kind});
    result_.a_to_b[i].push_back(j);
    result_.b_to_a[j].push_back(i);
    if (kind == MatchKind::kTerminal || kind == MatchKind::kPropagated || kind == MatchKind::kAssigned) {
      result_.a_partner[i] = j;
      result_.b_partner[j] = i;
      frontier_.push({cost, i, j});
    }
  }

  // One-to-one optimal assignment between the free nodes of two subsets.
  void AssignSubset(const std::vector<int>& rows, const std::vector<int>& cols, MatchKind kind) {
    if (rows.empty() || cols.empty()) return;
    std::vector<double> m(rows.size() * cols.size(), kForbidden);
    bool any = false;
    for (size_t x = 0; x < rows.size(); ++x)
      for (size_t y = 0; y < cols.size(); ++y) {
        const double c = cost_[Index(rows[x], cols[y])];
        if (c < o_.gate) m[x * cols.size() + y] = c, any = true;
      }
    if (!any) return;
    const std::vector<int> assign =
        SolveAssignment(m, static_cast<int>(rows.size()), static_cast<int>(cols.size()), kForbidden);
    for (size_t x = 0; x < rows.size(); ++x)
      if (assign[x] >= 0) Add(rows[x], cols[assign[x]], m[x * cols.size() + assign[x]], kind);
  }

  void Propagate() {
    const auto& an = a_.level[r_].nodes;
    const auto& bn = b_.level[r_].nodes;
    while (!frontier_.empty()) {
      const auto [c, i, j] = frontier_.top();
      frontier_.pop();
      (void)c;
      std::vector<int> fa, fb;
      for (int n : an[i].neighbors)
        if (result_.a_partner[n] < 0) fa.push_back(n);
      for (int n : bn[j].neighbors)
        if (result_.b_partner[n] < 0) fb.push_back(n);
      if (fa.empty() || fb.empty()) continue;
      // A step along the branch must go the same way in μ.
      std::vector<double> m(fa.size() * fb.size(), kForbidden);
      bool any = false;
      for (size_t x = 0; x < fa.size(); ++x)
        for (size_t y = 0; y < fb.size(); ++y) {
          const int step_a = an[fa[x]].interval - an[i].interval;
          const int step_b = bn[fb[y]].interval - bn[j].interval;
          if (std::abs(step_a - step_b) > 1) continue;
          const double cost = cost_[Index(fa[x], fb[y])];
          if (cost < o_.gate) m[x * fb.size() + y] = cost, any = true;
        }
      if (!any) continue;
      const std::vector<int> assign =
          SolveAssignment(m, static_cast<int>(fa.size()), static_cast<int>(fb.size()), kForbidden);
      for (size_t x = 0; x < fa.size(); ++x)
        if (assign[x] >= 0) Add(fa[x], fb[assign[x]], m[x * fb.size() + assign[x]], MatchKind::kPropagated);
    }
  }

  const ReebGraph& a_;
  const ReebGraph& b_;
  int r_, na_, nb_;
  const MatchOptions& o_;
  std::vector<double> cost_, multi_cost_;
  LevelMatch result_;
  // Pairs whose neighbours are still to be propagated to, cheapest first
  // (ties by node ids, so the order is deterministic).
  std::priority_queue<std::tuple<double, int, int>, std::vector<std::tuple<double, int, int>>,
                      std::greater<std::tuple<double, int, int>>>
      frontier_;
};

}  // namespace

double MatchCost(const ReebGraph& a, const ReebGraph& b, int r, int ia, int ib, const Vec3& predicted_a,
                 double length_scale, const MatchOptions& options) {
  const CostTerms c = PairCost(a, b, r, ia, ib, predicted_a, length_scale, options);
  return c.position + c.other;
}

std::vector<int> SolveAssignment(const std::vector<double>& cost, int rows, int cols, double forbidden) {
  std::vector<int> result(rows, -1);
  if (rows == 0 || cols == 0) return result;
  // Kuhn-Munkres with potentials on an n x m matrix, n <= m (transpose
  // otherwise). Forbidden entries get a large finite cost so a complete
  // assignment always exists; pairs that land on them are dropped.
  const bool transpose = rows > cols;
  const int n = transpose ? cols : rows, m = transpose ? rows : cols;
  double big = 1.0;
  for (double c : cost)
    if (c < forbidden) big = std::max(big, std::abs(c));
  big = big * (n + 1) * 4 + 1;
  auto at = [&](int i, int j) {  // 1-based
    const double c = transpose ? cost[static_cast<size_t>(j - 1) * cols + (i - 1)]
                               : cost[static_cast<size_t>(i - 1) * cols + (j - 1)];
    return c < forbidden ? c : big;
  };
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0), v(m + 1, 0);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<char> used(m + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = at(i0, j) - u[i0] - v[j];
        if (cur < minv[j]) minv[j] = cur, way[j] = j0;
        if (minv[j] < delta) delta = minv[j], j1 = j;
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0);
  }
  for (int j = 1; j <= m; ++j) {
    if (p[j] == 0) continue;
    const int row = transpose ? j - 1 : p[j] - 1;
    const int col = transpose ? p[j] - 1 : j - 1;
    if (cost[static_cast<size_t>(row) * cols + col] < forbidden) result[row] = col;
  }
  return result;
}

GraphMatch MatchGraphs(const ReebGraph& a, const ReebGraph& b, const MatchOptions& options,
                       const std::vector<Vec3>& predicted_a) {
  GraphMatch match;
  const int R = std::min(a.levels, b.levels);
  if (a.level.empty() || b.level.empty()) return match;
  const auto predicted = PredictLevels(a, predicted_a);
  const double length = LengthScale(b);
  match.level.resize(R + 1);
  for (int r = 0; r <= R; ++r) {
    LevelMatcher matcher(a, b, r, predicted[r], length, r > 0 ? &match.level[r - 1] : nullptr, options);
    match.level[r] = matcher.Run();
  }
  return match;
}

}  // namespace amrg
