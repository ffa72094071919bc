// Quaternion algebra: properties on random cases, degenerate inputs, and Eigen as an outside oracle.
//
// Tolerances are in units of the machine epsilon ε of the Scalar under test (u = ε/2 is the unit
// roundoff), derived from the operation count of each path; each test states its derivation.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core_test_util.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/core/rotation.hpp"

namespace imulab {
namespace {

using test::kCases;
using test::kEps;
using test::kSeed;

template <typename S>
class QuaternionTest : public ::testing::Test {};
TYPED_TEST_SUITE(QuaternionTest, test::Scalars);

// ---- thresholds --------------------------------------------------------------------------------

TYPED_TEST(QuaternionTest, TabledEpsilonPowersMatchCmath) {
  using S = TypeParam;
  using E = detail::Eps<S>;
  EXPECT_EQ(E::eps, kEps<S>);
  EXPECT_NEAR(E::sqrt_eps, std::sqrt(kEps<S>), 2 * kEps<S> * E::sqrt_eps);
  EXPECT_NEAR(E::cbrt_eps, std::cbrt(kEps<S>), 2 * kEps<S> * E::cbrt_eps);
  EXPECT_NEAR(E::root4_eps, std::sqrt(std::sqrt(kEps<S>)), 2 * kEps<S> * E::root4_eps);
}

// ---- oracles -----------------------------------------------------------------------------------

TYPED_TEST(QuaternionTest, NinetyDegreesAboutZMapsXToY) {
  using S = TypeParam;
  const auto r = from_axis_angle<S>(Vec3<S>::UnitZ(), kPi<S> / S(2));
  ASSERT_TRUE(r.ok());
  // q = (cos 45°, 0, 0, sin 45°) by hand; rotate() is ~6 roundings on O(1) values: 4ε.
  EXPECT_NEAR(r.q.w, std::sqrt(S(0.5)), 2 * kEps<S>);
  EXPECT_NEAR(r.q.z, std::sqrt(S(0.5)), 2 * kEps<S>);
  const Vec3<S> y = rotate(r.q, Vec3<S>::UnitX());
  EXPECT_NEAR(y.x(), S(0), 4 * kEps<S>);
  EXPECT_NEAR(y.y(), S(1), 4 * kEps<S>);
  EXPECT_NEAR(y.z(), S(0), 4 * kEps<S>);
  const Vec3<S> back = rotate_inverse(r.q, Vec3<S>::UnitY());
  EXPECT_NEAR(back.x(), S(1), 4 * kEps<S>);
  EXPECT_NEAR(back.y(), S(0), 4 * kEps<S>);
}

TYPED_TEST(QuaternionTest, HamiltonUnitProducts) {
  using S = TypeParam;
  const Quaternion<S> i{0, 1, 0, 0}, j{0, 0, 1, 0}, k{0, 0, 0, 1};
  // ij = k, jk = i, ki = j, i² = −1: exact in any precision.
  EXPECT_EQ(i * j, k);
  EXPECT_EQ(j * k, i);
  EXPECT_EQ(k * i, j);
  EXPECT_EQ(i * i, (Quaternion<S>{-1, 0, 0, 0}));
  EXPECT_EQ(j * i, negate(k));
}

// Eigen::Quaternion stores [x y z w]; building it from our components by name is the point of the
// test (a storage-order mix-up would show here).
template <typename S>
Eigen::Quaternion<S> eig(const Quaternion<S>& q) {
  Eigen::Quaternion<S> e;
  e.w() = q.w;
  e.x() = q.x;
  e.y() = q.y;
  e.z() = q.z;
  return e;
}

TYPED_TEST(QuaternionTest, AgreesWithEigenOnRandomCases) {
  using S = TypeParam;
  std::mt19937 rng(kSeed);
  // Products and rotations: ≤ 4 products + 3 sums per component (γ₄ ≈ 2ε relative to |p||q| = 1),
  // and both sides round independently: 8ε. slerp and angular distance go through sin/acos/atan2 on
  // both sides: 64ε (Eigen's angularDistance uses 2·atan2 too, its slerp uses acos: it is the
  // less accurate side near Ω = 0, hence the Ω > 0.1 restriction for slerp below).
  for (int n = 0; n < kCases; ++n) {
    const Quaternion<S> p = test::random_quat<S>(rng), q = test::random_quat<S>(rng);
    const Vec3<S> v = test::random_vec<S>(rng);
    const Quaternion<S> pq = p * q;
    const Eigen::Quaternion<S> epq = eig(p) * eig(q);
    ASSERT_NEAR(pq.w, epq.w(), 8 * kEps<S>);
    ASSERT_NEAR(pq.x, epq.x(), 8 * kEps<S>);
    ASSERT_NEAR(pq.y, epq.y(), 8 * kEps<S>);
    ASSERT_NEAR(pq.z, epq.z(), 8 * kEps<S>);
    const Vec3<S> rv = rotate(q, v), erv = eig(q) * v;
    ASSERT_LE((rv - erv).norm(), 16 * kEps<S> * (S(1) + v.norm()));
    ASSERT_NEAR(angle_between(p, q), eig(p).angularDistance(eig(q)), 64 * kEps<S>);
    const S t = test::uniform<S>(rng, 0.0, 1.0);
    if (test::orientation_distance(p, q) > 0.2) {
      const Quaternion<S> s = slerp(p, q, t);
      const Eigen::Quaternion<S> es = eig(p).slerp(t, eig(q));
      ASSERT_LE(test::orientation_distance(s, from_eigen(es)), 64 * kEps<S>) << n;
    }
    const Vec3<S> rotvec = test::random_vec<S>(rng);
    const Eigen::AngleAxis<S> aa(rotvec.norm(), rotvec.normalized());
    ASSERT_LE(test::quat_distance_up_to_sign(exp_map(rotvec), from_eigen(Eigen::Quaternion<S>(aa))),
              16 * kEps<S> * (S(1) + rotvec.norm()));
    const Vec3<S> a = test::random_vec<S>(rng), b = test::random_vec<S>(rng);
    if (a.normalized().dot(b.normalized()) > S(-0.9)) {  // Eigen's own 180° handling is an SVD
      const auto r = from_two_vectors(a, b);
      ASSERT_TRUE(r.ok());
      ASSERT_LE(test::orientation_distance(r.q, from_eigen(Eigen::Quaternion<S>::FromTwoVectors(a, b))),
                128 * kEps<S>);
    }
  }
}

TYPED_TEST(QuaternionTest, EigenConversionsKeepComponentNames) {
  using S = TypeParam;
  const Quaternion<S> q{S(0.1), S(0.2), S(0.3), S(0.4)};
  const Eigen::Quaternion<S> e = to_eigen(q);
  EXPECT_EQ(e.w(), q.w);
  EXPECT_EQ(e.x(), q.x);
  EXPECT_EQ(e.z(), q.z);
  EXPECT_EQ(from_eigen(e), q);
}

// ---- properties --------------------------------------------------------------------------------

TYPED_TEST(QuaternionTest, UnitNormPreservedByProductSlerpExp) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 1);
  // Inputs are unit within 1 rounding per component (≤ ε). A product adds ≤ γ₄ per component,
  // i.e. ≤ 4u·|p||q| → ≤ 2ε on the norm; with the inputs' ε each: 4ε, doubled: 8ε.
  // slerp ends in normalise: ≤ 2ε (see RandomWalk), doubled: 4ε. exp: cos² + (k·|v|)² with ≤ 1 ulp
  // on cos and sin and 3 roundings on k·v: ≤ 4ε, doubled: 8ε.
  for (int n = 0; n < kCases; ++n) {
    const Quaternion<S> p = test::random_quat<S>(rng), q = test::random_quat<S>(rng);
    ASSERT_LE(std::fabs(test::norm_ld(p * q) - 1), 8 * kEps<S>);
    ASSERT_LE(std::fabs(test::norm_ld(slerp(p, q, test::uniform<S>(rng, -0.5, 1.5))) - 1), 4 * kEps<S>);
    ASSERT_LE(std::fabs(test::norm_ld(exp_map(test::random_vec<S>(rng, 2.0))) - 1), 8 * kEps<S>);
    ASSERT_LE(std::fabs(test::norm_ld(exp_map(test::random_vec<S>(rng, 1e-3))) - 1), 8 * kEps<S>);
  }
}

TYPED_TEST(QuaternionTest, ExpOfLogIsIdentityMap) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 2);
  // log: |u| (2 roundings), atan2 (≤ 1 ulp), one division, a scaling: ≤ 6 roundings relative to θ;
  // exp: sqrt, sin, cos, a division, a scaling: ≤ 6 more. On the 4-vector: 12 roundings ≈ 6ε per
  // component; 4 components: 16ε.
  for (int n = 0; n < kCases; ++n) {
    const Quaternion<S> q = normalise(test::random_quat<S>(rng)).q;
    const Vec3<S> v = log_map(q);
    ASSERT_LE(v.norm(), kPi<S> * (S(1) + 2 * kEps<S>)) << "log must pick the shortest rotation";
    ASSERT_LE(test::quat_distance_up_to_sign(exp_map(v), q), 16 * kEps<S>) << n;
    // And near the identity, where the Taylor branches of both run.
    const Vec3<S> small = test::random_vec<S>(rng, 1e-3);
    const Vec3<S> back = log_map(exp_map(small));
    ASSERT_LE((back - small).norm(), 16 * kEps<S> * small.norm()) << n;
  }
}

TYPED_TEST(QuaternionTest, RotateEqualsMatrixTimesVector) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 3);
  // rotate(): two cross products and two axpys, ≤ 8 roundings on terms bounded by 2|v|: 8ε|v|.
  // R(q)·v: matrix entries carry ≤ 8ε (see rotation_test), a 3-term dot adds 2u: ≤ 16ε|v|. Sum: 24ε,
  // rounded up: 32ε·|v|.
  for (int n = 0; n < kCases; ++n) {
    const Quaternion<S> q = normalise(test::random_quat<S>(rng)).q;
    const Vec3<S> v = test::random_vec<S>(rng, 10.0);
    ASSERT_LE((rotate(q, v) - to_rotation_matrix(q) * v).norm(), 32 * kEps<S> * v.norm());
    ASSERT_LE((rotate_inverse(q, v) - to_rotation_matrix(q).transpose() * v).norm(), 32 * kEps<S> * v.norm());
    ASSERT_LE((rotate_inverse(q, rotate(q, v)) - v).norm(), 32 * kEps<S> * v.norm());
  }
}

TYPED_TEST(QuaternionTest, FromTwoVectorsMapsAToB) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 4);
  // â, b̂: 2 normalisations (≤ 2ε each). d, a×b: ≤ 3ε. Quaternion: a normalise or atan2/sin/cos
  // (≤ 4ε). rotate: ≤ 8ε. Sum ≈ 19ε, rounded up: 32ε. The angle of q must equal the angle between a
  // and b (the shortest rotation) within the same budget.
  for (int n = 0; n < kCases; ++n) {
    const Vec3<S> a = test::random_vec<S>(rng, 5.0), b = test::random_vec<S>(rng, 0.1);
    const auto r = from_two_vectors(a, b);
    ASSERT_TRUE(r.ok());
    ASSERT_GE(r.q.w, S(0));
    ASSERT_LE(std::fabs(test::norm_ld(r.q) - 1), 4 * kEps<S>);
    ASSERT_LE((rotate(r.q, Vec3<S>(a.normalized())) - b.normalized()).norm(), 32 * kEps<S>) << n;
    const Vec3<double> ad = a.template cast<double>(), bd = b.template cast<double>();
    const double ab = std::atan2(ad.cross(bd).norm(), ad.dot(bd));
    ASSERT_NEAR(angle_between(Quaternion<S>::identity(), r.q), ab, 32 * kEps<S>) << n;
  }
}

TYPED_TEST(QuaternionTest, RandomWalkKeepsUnitNorm) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 5);
  std::normal_distribution<S> rate(S(0), S(1));  // rad/s
  const S dt = S(0.005);                         // s (200 Hz, the MPU6050 rate of the thesis set-up)
  // Each step renormalises, so the error cannot accumulate: after any number of steps ||q| − 1| is
  // the error of one normalise(), ≤ 4u (dot of 4 squares) / 2 (sqrt halves it) + u (sqrt) + u (the
  // division) = 4u = 2ε. Tolerance 2·(2ε) = 4ε: float 4.8·10⁻⁷, double 8.9·10⁻¹⁶. (Without
  // renormalising, the same walk drifts like √N·ε to N·ε: 10⁻⁴..10⁻¹ in float after 10⁶ steps.)
  Quaternion<S> q = Quaternion<S>::identity();
  double worst = 0;
  for (int n = 0; n < 1'000'000; ++n) {
    const Vec3<S> w(rate(rng), rate(rng), rate(rng));
    q = normalise(q * exp_map(Vec3<S>(w * dt))).q;
    if ((n & 1023) == 0 || n == 999'999) worst = std::fmax(worst, std::fabs(test::norm_ld(q) - 1));
  }
  EXPECT_TRUE(is_finite(q));
  EXPECT_LE(worst, 4 * kEps<S>);
}

// ---- degenerate and edge cases -----------------------------------------------------------------

TYPED_TEST(QuaternionTest, NormaliseDegenerateAndNonFinite) {
  using S = TypeParam;
  const auto zero = normalise(Quaternion<S>{0, 0, 0, 0});
  EXPECT_EQ(zero.status, MathStatus::Degenerate);
  EXPECT_EQ(zero.q, Quaternion<S>::identity());
  const auto tiny = normalise(Quaternion<S>{kEps<S> / 4, 0, kEps<S> / 4, 0});
  EXPECT_EQ(tiny.status, MathStatus::Degenerate);
  EXPECT_EQ(tiny.q, Quaternion<S>::identity());
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  for (const Quaternion<S>& bad : {Quaternion<S>{nan, 0, 0, 0}, Quaternion<S>{1, 0, inf, 0}}) {
    const auto r = normalise(bad);
    EXPECT_EQ(r.status, MathStatus::NonFinite);
    EXPECT_FALSE(is_finite(r.q)) << "a NaN input must not come back looking like an orientation";
  }
  // Huge components: the squares overflow, norm() rescales.
  const S big = std::numeric_limits<S>::max() / S(4);
  const auto h = normalise(Quaternion<S>{big, big, 0, 0});
  EXPECT_TRUE(h.ok());
  EXPECT_NEAR(h.q.w, std::sqrt(S(0.5)), 2 * kEps<S>);
  EXPECT_NEAR(norm(Quaternion<S>{big, big, 0, 0}) / big, std::sqrt(S(2)), 4 * kEps<S>);
  EXPECT_EQ(norm(Quaternion<S>{0, 0, 0, 0}), S(0));
  EXPECT_TRUE(std::isnan(norm(Quaternion<S>{nan, 0, 0, 0})));
}

TYPED_TEST(QuaternionTest, InverseIsConjugateOverNormSquared) {
  using S = TypeParam;
  const Quaternion<S> q{S(2), S(0), S(0), S(0)};
  const auto r = inverse(q);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r.q.w, S(0.5), kEps<S>);
  std::mt19937 rng(kSeed + 6);
  for (int n = 0; n < 100; ++n) {
    const Quaternion<S> p = test::random_quat<S>(rng);
    const Quaternion<S> s{p.w * 3, p.x * 3, p.y * 3, p.z * 3};
    const Quaternion<S> one = s * inverse(s).q;  // ≤ 8ε as a product, plus the divisions: 16ε
    ASSERT_LE(test::quat_distance_up_to_sign(one, Quaternion<S>::identity()), 16 * kEps<S>);
  }
  EXPECT_EQ(inverse(Quaternion<S>{0, 0, 0, 0}).status, MathStatus::Degenerate);
  EXPECT_EQ(inverse(Quaternion<S>{std::numeric_limits<S>::quiet_NaN(), 0, 0, 0}).status,
            MathStatus::NonFinite);
}

TYPED_TEST(QuaternionTest, CanonicalPicksOneOfPlusMinusQ) {
  using S = TypeParam;
  EXPECT_EQ(canonical(Quaternion<S>{-1, 0, 0, 0}), Quaternion<S>::identity());
  EXPECT_EQ(canonical(Quaternion<S>{0, -1, 0, 0}), (Quaternion<S>{0, 1, 0, 0}));  // w = 0: next component
  EXPECT_EQ(canonical(Quaternion<S>{0, 0, 0, -1}), (Quaternion<S>{0, 0, 0, 1}));
  std::mt19937 rng(kSeed + 7);
  for (int n = 0; n < 1000; ++n) {
    const Quaternion<S> q = test::random_quat<S>(rng);
    ASSERT_EQ(canonical(q), canonical(negate(q)));
    ASSERT_GE(canonical(q).w, S(0));
  }
}

TYPED_TEST(QuaternionTest, FromTwoVectorsAntiparallel) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 8);
  std::vector<Vec3<S>> axes{Vec3<S>::UnitX(),  Vec3<S>::UnitY(),         Vec3<S>::UnitZ(),
                            -Vec3<S>::UnitZ(), test::random_vec<S>(rng), test::random_vec<S>(rng, 1e3)};
  for (const Vec3<S>& a : axes) {
    const auto r = from_two_vectors(a, Vec3<S>(-a));
    ASSERT_TRUE(r.ok());
    EXPECT_TRUE(is_finite(r.q));
    EXPECT_LE(std::fabs(test::norm_ld(r.q) - 1), 4 * kEps<S>);
    // Exactly 180°: any axis ⟂ a is a shortest rotation; the image of â must be −â (budget as above).
    EXPECT_LE((rotate(r.q, Vec3<S>(a.normalized())) + a.normalized()).norm(), 32 * kEps<S>) << a.transpose();
    EXPECT_NEAR(angle_between(Quaternion<S>::identity(), r.q), kPi<S>, 32 * kEps<S>);
  }
  // Nearly antiparallel: the axis is re-projected ⟂ â, so the mapping holds to the same budget down
  // to an offset at rounding level, where the perpendicular fallback takes over.
  const Vec3<S> a = test::random_vec<S>(rng).normalized();
  const Vec3<S> perp = a.cross(Vec3<S>::UnitX()).normalized();
  for (double off : {1e-1, 1e-3, 1e-5, 1e-7, 1e-9, 1e-12, 0.0}) {
    const Vec3<S> b = (-a + S(off) * perp).normalized();
    const auto r = from_two_vectors(a, b);
    ASSERT_TRUE(r.ok());
    EXPECT_LE((rotate(r.q, a) - b).norm(), 32 * kEps<S>) << off;
  }
}

TYPED_TEST(QuaternionTest, FromTwoVectorsZeroAndNaN) {
  using S = TypeParam;
  const Vec3<S> z = Vec3<S>::Zero(), x = Vec3<S>::UnitX();
  for (const auto& r : {from_two_vectors(z, x), from_two_vectors(x, z), from_two_vectors(z, z),
                        from_two_vectors(Vec3<S>(std::numeric_limits<S>::denorm_min(), 0, 0), x)}) {
    EXPECT_EQ(r.status, MathStatus::Degenerate);
    EXPECT_EQ(r.q, Quaternion<S>::identity());
  }
  const Vec3<S> bad(std::numeric_limits<S>::quiet_NaN(), 0, 0);
  EXPECT_EQ(from_two_vectors(bad, x).status, MathStatus::NonFinite);
  EXPECT_FALSE(is_finite(from_two_vectors(x, bad).q));
  // Same direction: exactly the identity.
  const auto same = from_two_vectors(Vec3<S>(S(1), S(2), S(3)), Vec3<S>(S(2), S(4), S(6)));
  EXPECT_TRUE(same.ok());
  EXPECT_LE(test::quat_distance_up_to_sign(same.q, Quaternion<S>::identity()), 4 * kEps<S>);
  // Huge and tiny lengths are rescaled before squaring.
  const S big = std::numeric_limits<S>::max() / S(2), small = std::numeric_limits<S>::min() * S(4);
  const auto hb = from_two_vectors(Vec3<S>(big, 0, 0), Vec3<S>(0, small, 0));
  ASSERT_TRUE(hb.ok());
  EXPECT_LE((rotate(hb.q, x) - Vec3<S>::UnitY()).norm(), 32 * kEps<S>);
}

TYPED_TEST(QuaternionTest, FromAxisAngleZeroAxis) {
  using S = TypeParam;
  const auto r = from_axis_angle<S>(Vec3<S>::Zero(), S(1));
  EXPECT_EQ(r.status, MathStatus::Degenerate);
  EXPECT_EQ(r.q, Quaternion<S>::identity());
  EXPECT_EQ(from_axis_angle<S>(Vec3<S>::UnitX(), std::numeric_limits<S>::quiet_NaN()).status,
            MathStatus::NonFinite);
}

TYPED_TEST(QuaternionTest, SlerpEdgeCases) {
  using S = TypeParam;
  std::mt19937 rng(kSeed + 9);
  for (int n = 0; n < 1000; ++n) {
    const Quaternion<S> q = normalise(test::random_quat<S>(rng)).q;
    const S t = test::uniform<S>(rng, 0.0, 1.0);
    // With itself and with −q (the same orientation): the shortest path has length 0, the nlerp
    // fallback returns q (a normalise of q: ≤ 2ε).
    const Quaternion<S> a = slerp(q, q, t), b = slerp(q, negate(q), t);
    ASSERT_TRUE(is_finite(a) && is_finite(b));
    ASSERT_LE(test::quat_distance_up_to_sign(a, q), 4 * kEps<S>);
    ASSERT_LE(test::quat_distance_up_to_sign(b, q), 4 * kEps<S>);
    // End points, and the shortest path: the midpoint of q and −p is halfway along the short arc.
    const Quaternion<S> p = normalise(test::random_quat<S>(rng)).q;
    ASSERT_LE(test::quat_distance_up_to_sign(slerp(q, p, S(0)), q), 8 * kEps<S>);
    ASSERT_LE(test::quat_distance_up_to_sign(slerp(q, p, S(1)), p), 8 * kEps<S>);
    const double full = test::orientation_distance(q, p);
    const Quaternion<S> m = slerp(q, negate(p), S(0.5));
    ASSERT_NEAR(test::orientation_distance(q, m), full / 2, 32 * kEps<S>);
    ASSERT_NEAR(test::orientation_distance(m, p), full / 2, 32 * kEps<S>);
    // Nearly parallel (Ω around the nlerp threshold): still on the arc, no 0/0.
    const Quaternion<S> near =
        normalise(q * exp_map(Vec3<S>(test::random_vec<S>(rng, double(detail::Eps<S>::cbrt_eps))))).q;
    const Quaternion<S> s = slerp(q, near, t);
    ASSERT_TRUE(is_finite(s));
    ASSERT_NEAR(test::orientation_distance(q, s), double(t) * test::orientation_distance(q, near),
                16 * kEps<S>);
  }
  const Quaternion<S> nan{std::numeric_limits<S>::quiet_NaN(), 0, 0, 0};
  EXPECT_FALSE(is_finite(slerp(Quaternion<S>::identity(), nan, S(0.5))));
  EXPECT_FALSE(is_finite(slerp(nan, Quaternion<S>::identity(), S(0.5))));
}

TYPED_TEST(QuaternionTest, ExpLogAtZeroAndPi) {
  using S = TypeParam;
  EXPECT_EQ(exp_map(Vec3<S>::Zero()), Quaternion<S>::identity());
  EXPECT_EQ(log_map(Quaternion<S>::identity()), Vec3<S>::Zero());
  EXPECT_EQ(log_map(Quaternion<S>{-1, 0, 0, 0}), Vec3<S>::Zero());  // −1 is the identity rotation
  // Tiny angles keep full relative precision (no 1 − cos cancellation, no 0/0).
  const Vec3<S> tiny(S(1e-20), S(-2e-20), S(3e-20));
  const Quaternion<S> qt = exp_map(tiny);
  EXPECT_EQ(qt.w, S(1));
  EXPECT_NEAR(qt.x, S(0.5e-20), S(0.5e-20) * kEps<S>);
  EXPECT_LE((log_map(qt) - tiny).norm(), 2 * kEps<S> * tiny.norm());
  // Half turn about x: log returns angle π (either sign of the axis is shortest).
  const Vec3<S> half = log_map(Quaternion<S>{0, 1, 0, 0});
  EXPECT_NEAR(half.x(), kPi<S>, 4 * kEps<S>);
  // Just past π, log takes the short way round: θ = π + δ comes back as −(π − δ) about the same axis.
  const Vec3<S> past(kPi<S> + S(0.1), 0, 0);
  EXPECT_NEAR(log_map(exp_map(past)).x(), -(kPi<S> - S(0.1)), 16 * kEps<S>);
  // Non-finite and zero inputs come back NaN.
  EXPECT_FALSE(is_finite(exp_map(Vec3<S>(std::numeric_limits<S>::quiet_NaN(), 0, 0))));
  EXPECT_FALSE(is_finite(exp_map(Vec3<S>(std::numeric_limits<S>::infinity(), 0, 0))));
  EXPECT_FALSE(is_finite(log_map(Quaternion<S>{0, 0, 0, 0})));
  EXPECT_FALSE(is_finite(log_map(Quaternion<S>{std::numeric_limits<S>::quiet_NaN(), 0, 0, 0})));
}

TYPED_TEST(QuaternionTest, AngleBetweenKnownValues) {
  using S = TypeParam;
  const Quaternion<S> a = from_axis_angle<S>(Vec3<S>::UnitZ(), S(0.3)).q;
  const Quaternion<S> b = from_axis_angle<S>(Vec3<S>::UnitZ(), S(1.0)).q;
  EXPECT_NEAR(angle_between(a, b), S(0.7), 8 * kEps<S>);
  EXPECT_NEAR(angle_between(a, negate(b)), S(0.7), 8 * kEps<S>);  // sign-independent
  EXPECT_EQ(angle_between(a, a), S(0));
  EXPECT_NEAR(angle_between(Quaternion<S>::identity(), Quaternion<S>{0, 0, 1, 0}), kPi<S>, 4 * kEps<S>);
}

}  // namespace
}  // namespace imulab
