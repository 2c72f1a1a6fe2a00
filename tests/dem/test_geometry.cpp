// Closest-surface queries of the analytic primitives.
#include <gtest/gtest.h>

#include "milltwin/dem/geometry.hpp"

using namespace milltwin::dem;

TEST(Geometry, PlaneIsOneSided) {
  const auto p = Primitive::plane({0, 0, 1}, {0, 0, 1});
  const auto c = surface_contact(p, {5, 3, 1.002}, 0.003);
  ASSERT_TRUE(c.valid);
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_EQ(c.normal, (Vec3{0, 0, -1}));
}

TEST(Geometry, DiskFaceAndRim) {
  const auto d = Primitive::disk({0, 0, 0}, {0, 0, 1}, 0.01);
  auto c = surface_contact(d, {0.005, 0, -0.002}, 0.003);  // below the face
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.z, 1.0, 1e-15);
  c = surface_contact(d, {0.012, 0, 0}, 0.003);  // beside the rim
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.x, -1.0, 1e-15);
}

TEST(Geometry, AnnulusOpening) {
  const auto a = Primitive::annulus({0, 0, 0}, {0, 0, 1}, 0.008, 0.02);
  auto c = surface_contact(a, {0.0, 0, 0.001}, 0.003);  // on the axis of the opening: no unique point
  EXPECT_FALSE(c.valid);
  c = surface_contact(a, {0.006, 0, 0.0}, 0.003);  // in the opening, near the inner rim
  ASSERT_TRUE(c.valid);
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.x, 1.0, 1e-15);
  c = surface_contact(a, {0.012, 0, 0.002}, 0.003);  // above the ring
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.z, -1.0, 1e-15);
}

TEST(Geometry, CylinderInsideIsFinite) {
  const auto cy = Primitive::cylinder_inside({0, 0, 0}, {0, 0, 1}, 0.05, 0.1);
  auto c = surface_contact(cy, {0.048, 0, 0.05}, 0.003);
  ASSERT_TRUE(c.valid);
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.x, 1.0, 1e-15);
  EXPECT_FALSE(surface_contact(cy, {0.048, 0, 0.11}, 0.003).valid);
}

TEST(Geometry, CapsuleAndSphere) {
  const auto cap = Primitive::capsule({-0.01, 0, 0}, {0.01, 0, 0}, 0.002);
  auto c = surface_contact(cap, {0.005, 0, 0.004}, 0.003);
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.z, -1.0, 1e-15);
  c = surface_contact(cap, {0.014, 0, 0}, 0.003);  // beyond end b: the hemispherical cap
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  const auto s = Primitive::sphere({0, 0, 0}, 0.01);
  c = surface_contact(s, {0, 0.012, 0}, 0.003);
  EXPECT_NEAR(c.overlap_m, 0.001, 1e-15);
  EXPECT_NEAR(c.normal.y, -1.0, 1e-15);
}
