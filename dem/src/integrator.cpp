// Velocity Verlet's kicks and drift over the balls (the bodies' own: bodies.cpp).
#include <algorithm>
#include <cstring>
#include <type_traits>

#include "engine.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

// Two balls at a time: their six components are three pairs of doubles (x0 y0 | z0 x1 |
// y1 z1), each pair one two-lane operation (GCC's vector extension: SSE2 on any x86-64)
// with the scales (a a | a b | b b); the same operations per component as the scalar
// form (kick_v, kick_w), so the same bits.
using V2 = double __attribute__((vector_size(16)));
static_assert(sizeof(Vec3) == 3 * sizeof(double) && std::is_trivially_copyable_v<Vec3>);
// the k-th pair of doubles of a run of balls' vectors, and back
V2 ld(const Vec3* q, int k) {
  V2 r;
  std::memcpy(&r, reinterpret_cast<const char*>(q) + 16 * k, sizeof r);
  return r;
}
void st(Vec3* q, int k, V2 r) { std::memcpy(reinterpret_cast<char*>(q) + 16 * k, &r, sizeof r); }

}  // namespace

// The ball pass of a step: the previous step's second kick when it was deferred
// (`Pending`; both half kicks use the previous step's force), this step's first kick and
// the drift; the largest displacement since the rebuild (returned) and largest speed
// (vm2). One pass over the balls' arrays instead of three.
template <bool Pending>
double Simulation::Impl::kick_drift_pairs(long pairs, double dt, double h, double& vm2) {
  double m2 = 0.0, s2 = 0.0;
  const V2 vdt = {dt, dt};
  Vec3* px = x.data();
  Vec3* pv = v.data();
  Vec3* pw = w.data();
  const Vec3* pf = f.data();
  const Vec3* pt = tq.data();
  const Vec3* pr = x_at_rebuild.data();
  const double* im = inv_mass.data();
  const double* ii = inv_inertia.data();
  double* d2 = disp2.data();
#pragma omp for schedule(static) nowait
  for (long pi = 0; pi < pairs; ++pi) {
    const long i = 2 * pi;
    const double am = h * im[i], bm = h * im[i + 1], ai = h * ii[i], bi = h * ii[i + 1];
    const V2 sm0 = {am, am}, sm1 = {am, bm}, sm2 = {bm, bm};
    const V2 si0 = {ai, ai}, si1 = {ai, bi}, si2 = {bi, bi};
    const V2 dv0 = ld(pf + i, 0) * sm0, dv1 = ld(pf + i, 1) * sm1, dv2 = ld(pf + i, 2) * sm2;
    const V2 dw0 = ld(pt + i, 0) * si0, dw1 = ld(pt + i, 1) * si1, dw2 = ld(pt + i, 2) * si2;
    V2 v0 = ld(pv + i, 0), v1 = ld(pv + i, 1), v2 = ld(pv + i, 2);
    V2 w0 = ld(pw + i, 0), w1 = ld(pw + i, 1), w2 = ld(pw + i, 2);
    if (Pending) {
      v0 += dv0; v1 += dv1; v2 += dv2;
      w0 += dw0; w1 += dw1; w2 += dw2;
    }
    v0 += dv0; v1 += dv1; v2 += dv2;
    w0 += dw0; w1 += dw1; w2 += dw2;
    st(pv + i, 0, v0); st(pv + i, 1, v1); st(pv + i, 2, v2);
    st(pw + i, 0, w0); st(pw + i, 1, w1); st(pw + i, 2, w2);
    const V2 x0 = ld(px + i, 0) + v0 * vdt, x1 = ld(px + i, 1) + v1 * vdt, x2 = ld(px + i, 2) + v2 * vdt;
    st(px + i, 0, x0); st(px + i, 1, x1); st(px + i, 2, x2);
    const V2 e0 = x0 - ld(pr + i, 0), e1 = x1 - ld(pr + i, 1), e2 = x2 - ld(pr + i, 2);
    const V2 q0 = e0 * e0, q1 = e1 * e1, q2 = e2 * e2;
    const double da = (q0[0] + q0[1]) + q1[0], db = (q1[1] + q2[0]) + q2[1];
    d2[i] = da;
    d2[i + 1] = db;
    m2 = std::max(m2, std::max(da, db));
    const V2 u0 = v0 * v0, u1 = v1 * v1, u2 = v2 * v2;
    s2 = std::max(s2, std::max((u0[0] + u0[1]) + u1[0], (u1[1] + u2[0]) + u2[1]));
  }
  vm2 = s2;
  return m2;
}

// Each thread's largest squared displacement and speed go to thread_max.
void Simulation::Impl::kick_drift(double dt, double h, bool pending) {
  const long N = n();
  double vm2 = 0.0;
  double m2 = pending ? kick_drift_pairs<true>(N / 2, dt, h, vm2) : kick_drift_pairs<false>(N / 2, dt, h, vm2);
  if (N % 2 != 0 && thread_id() == 0) {  // the odd last ball: the master's (its max is read after the barrier)
    const auto si = static_cast<std::size_t>(N - 1);
    const Vec3 dv = kick_v(si, h), dw = kick_w(si, h);
    Vec3 vi = v[si], wi = w[si];
    if (pending) { vi += dv; wi += dw; }
    vi += dv;
    wi += dw;
    v[si] = vi;
    w[si] = wi;
    x[si] += vi * dt;
    const double d2 = norm2(x[si] - x_at_rebuild[si]);
    disp2[si] = d2;
    m2 = std::max(m2, d2);
    vm2 = std::max(vm2, norm2(vi));
  }
  thread_max[static_cast<std::size_t>(thread_id()) * 8] = m2;
  thread_max[static_cast<std::size_t>(thread_id()) * 8 + 1] = vm2;
}

// The deferred second kick at the end of a run, so that between runs the state holds
// the full-step velocities (and f, tq this step's force) as without the deferral.
void Simulation::Impl::finish_kick(double h) {
  const long N = n();
  for (long i = 0; i < N; ++i) {
    const auto si = static_cast<std::size_t>(i);
    v[si] += kick_v(si, h);
    w[si] += kick_w(si, h);
  }
}

}  // namespace milltwin::dem
