// ParaView snapshots: the balls as points and the walls as surfaces, in VTK's XML PolyData
// format with the arrays appended as raw binary (exact doubles, a fraction of ASCII's
// size), collected over time by a .pvd file; or the older legacy ASCII .vtk of the balls.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "milltwin/dem/output.hpp"

namespace milltwin::dem {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kSegments = 48;  // around a cylinder, disk or capsule: smooth at any zoom ParaView offers

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

// One XML PolyData file: arrays are declared in the header with their offsets into the
// appended block, whose entries are a UInt64 byte count followed by the bytes.
class VtpFile {
 public:
  void array(std::string& xml, const char* type, const std::string& name, int components, const void* data,
             std::size_t bytes) {
    xml += "<DataArray type=\"" + std::string(type) + "\"";
    if (!name.empty()) xml += " Name=\"" + name + "\"";
    if (components > 1) xml += " NumberOfComponents=\"" + std::to_string(components) + "\"";
    xml += " format=\"appended\" offset=\"" + std::to_string(appended_.size()) + "\"/>\n";
    const std::uint64_t n = bytes;
    appended_.append(reinterpret_cast<const char*>(&n), sizeof n);
    appended_.append(static_cast<const char*>(data), bytes);
  }
  template <class T>
  void array(std::string& xml, const char* type, const std::string& name, int components, const std::vector<T>& v) {
    array(xml, type, name, components, v.data(), v.size() * sizeof(T));
  }
  Status save(const std::string& path, const std::string& head, const std::string& body) const {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    if (!f) return Error{"cannot open " + path + " for writing"};
    f << "<?xml version=\"1.0\"?>\n" << head
      << "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\""
      << (std::endian::native == std::endian::little ? "LittleEndian" : "BigEndian") << "\" header_type=\"UInt64\">\n"
      << body << "<AppendedData encoding=\"raw\">\n_";
    f.write(appended_.data(), static_cast<std::streamsize>(appended_.size()));
    f << "\n</AppendedData>\n</VTKFile>\n";
    f.close();
    if (!f) return Error{"error writing " + path};
    return Ok{};
  }

 private:
  std::string appended_;
};

std::string time_field(double t_s) {
  return "<FieldData>\n<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">" +
         fmt(t_s) + "</DataArray>\n</FieldData>\n";
}

// Two unit vectors perpendicular to the unit d and to each other.
void basis(const Vec3& d, Vec3& e1, Vec3& e2) {
  const Vec3 helper = std::abs(d.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  e1 = normalized(cross(d, helper));
  e2 = cross(d, e1);
}

// Surfaces as points and polygons (VTK's connectivity/offsets), one body id per polygon.
struct Mesh {
  std::vector<double> xyz;
  std::vector<std::int64_t> connectivity, offsets;
  std::vector<std::int32_t> body;
  std::vector<Vec3> points;
  std::int64_t add(const Vec3& p) {
    points.push_back(p);
    return static_cast<std::int64_t>(points.size()) - 1;
  }
  void polygon(std::initializer_list<std::int64_t> ids, int body_id) { polygon(std::vector<std::int64_t>(ids), body_id); }
  void polygon(const std::vector<std::int64_t>& ids, int body_id) {
    connectivity.insert(connectivity.end(), ids.begin(), ids.end());
    offsets.push_back(static_cast<std::int64_t>(connectivity.size()));
    body.push_back(body_id);
  }
  // A ring of kSegments points around c in the plane of e1, e2.
  std::int64_t ring(const Vec3& c, const Vec3& e1, const Vec3& e2, double r) {
    const std::int64_t first = static_cast<std::int64_t>(points.size());
    for (int k = 0; k < kSegments; ++k) {
      const double u = 2 * kPi * k / kSegments;
      add(c + e1 * (r * std::cos(u)) + e2 * (r * std::sin(u)));
    }
    return first;
  }
  void band(std::int64_t a, std::int64_t b, int body_id) {  // quads between two rings
    for (int k = 0; k < kSegments; ++k) {
      const int n = (k + 1) % kSegments;
      polygon({a + k, a + n, b + n, b + k}, body_id);
    }
  }
  void fan(std::int64_t centre, std::int64_t ring_first, int body_id) {
    for (int k = 0; k < kSegments; ++k) polygon({centre, ring_first + k, ring_first + (k + 1) % kSegments}, body_id);
  }
  // A sphere-swept segment a–b (a sphere when a == b): rings of latitude, poles fanned.
  void capsule(const Vec3& a, const Vec3& b, double r, int body_id) {
    Vec3 d = normalized(b - a);
    if (norm2(d) == 0) d = {0, 0, 1};
    Vec3 e1, e2;
    basis(d, e1, e2);
    constexpr int kLat = 6;  // rings per hemisphere
    const std::int64_t south = add(a - d * r);
    std::vector<std::int64_t> rings;
    for (int i = 1; i <= kLat; ++i) {  // a's hemisphere, up to its equator
      const double phi = -kPi / 2 + kPi / 2 * i / kLat;
      rings.push_back(ring(a + d * (r * std::sin(phi)), e1, e2, r * std::cos(phi)));
    }
    for (int i = 0; i < kLat; ++i) {  // b's hemisphere, from its equator
      const double phi = kPi / 2 * i / kLat;
      rings.push_back(ring(b + d * (r * std::sin(phi)), e1, e2, r * std::cos(phi)));
    }
    const std::int64_t north = add(b + d * r);
    fan(south, rings.front(), body_id);
    for (std::size_t i = 0; i + 1 < rings.size(); ++i) band(rings[i], rings[i + 1], body_id);
    fan(north, rings.back(), body_id);
  }
};

// Bounds of what the scene holds, for drawing unbounded planes as squares that cover it.
struct Bounds {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  void grow(const Vec3& p, double r) {
    lo = {std::min(lo.x, p.x - r), std::min(lo.y, p.y - r), std::min(lo.z, p.z - r)};
    hi = {std::max(hi.x, p.x + r), std::max(hi.y, p.y + r), std::max(hi.z, p.z + r)};
  }
  bool empty() const { return hi.x < lo.x; }
};

void add_primitive(Mesh& m, const Primitive& q, int body_id, const Bounds& scene) {
  Vec3 e1, e2;
  switch (q.kind) {
    case PrimitiveKind::cylinder_inside: {
      basis(q.direction, e1, e2);
      const std::int64_t a = m.ring(q.point_m, e1, e2, q.radius_m);
      const std::int64_t b = m.ring(q.point_m + q.direction * q.length_m, e1, e2, q.radius_m);
      m.band(a, b, body_id);
      break;
    }
    case PrimitiveKind::disk: {
      basis(q.direction, e1, e2);
      const std::int64_t c = m.add(q.point_m);
      m.fan(c, m.ring(q.point_m, e1, e2, q.radius_m), body_id);
      break;
    }
    case PrimitiveKind::annulus: {
      basis(q.direction, e1, e2);
      const std::int64_t in = m.ring(q.point_m, e1, e2, q.inner_radius_m);
      m.band(in, m.ring(q.point_m, e1, e2, q.radius_m), body_id);
      break;
    }
    case PrimitiveKind::frustum: {
      basis(q.direction, e1, e2);
      const std::int64_t a = m.ring(q.point_m, e1, e2, q.radius_m);
      const std::int64_t b = m.ring(q.point_m + q.direction * q.length_m, e1, e2, q.radius_b_m);
      m.band(a, b, body_id);
      break;
    }
    case PrimitiveKind::capsule: m.capsule(q.point_m, q.point_b_m, q.radius_m, body_id); break;
    case PrimitiveKind::sphere: m.capsule(q.point_m, q.point_m, q.radius_m, body_id); break;
    case PrimitiveKind::plane: {
      if (scene.empty()) break;
      // a square on the plane, centred where the scene's centre projects, as wide as the scene
      const Vec3 c = (scene.lo + scene.hi) * 0.5;
      const Vec3 o = c - q.direction * dot(c - q.point_m, q.direction);
      const double h = 0.5 * norm(scene.hi - scene.lo);
      basis(q.direction, e1, e2);
      const std::int64_t p0 = m.add(o + (e1 + e2) * -h), p1 = m.add(o + (e1 - e2) * h), p2 = m.add(o + (e1 + e2) * h),
                         p3 = m.add(o + (e2 - e1) * h);
      m.polygon({p0, p1, p2, p3}, body_id);
      break;
    }
  }
}

}  // namespace

SnapshotWriter::SnapshotWriter(std::string path_prefix, SnapshotFormat format)
    : prefix_(std::move(path_prefix)), format_(format) {}

// Power per ball since the previous snapshot; updates the books for the next one.
std::vector<double> SnapshotWriter::ball_power_W(const Simulation& sim) {
  const int n = sim.ball_count();
  const double span = sim.time_s() - last_t_s_;
  last_dissipated_J_.resize(static_cast<std::size_t>(n), 0.0);
  std::vector<double> pw(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double e = sim.dissipated_by_ball_J(i);
    pw[static_cast<std::size_t>(i)] = span > 0.0 ? (e - last_dissipated_J_[static_cast<std::size_t>(i)]) / span : 0.0;
    last_dissipated_J_[static_cast<std::size_t>(i)] = e;
  }
  return pw;
}

Result<std::string> SnapshotWriter::write(const Simulation& sim) {
  last_written_.clear();
  auto r = format_ == SnapshotFormat::legacy_vtk ? write_legacy(sim) : write_xml(sim);
  if (!r) return r;
  last_t_s_ = sim.time_s();
  ++count_;
  return r;
}

Result<std::string> SnapshotWriter::write_legacy(const Simulation& sim) {
  const std::string path = prefix_ + "_" + std::to_string(count_) + ".vtk";
  const int n = sim.ball_count();
  const std::vector<double> pw = ball_power_W(sim);
  std::ostringstream o;
  o << "# vtk DataFile Version 3.0\nmilltwin dem t=" << fmt(sim.time_s()) << " s\nASCII\nDATASET POLYDATA\nPOINTS " << n
    << " double\n";
  for (int i = 0; i < n; ++i) {
    const Vec3 p = sim.position_m(i);
    o << fmt(p.x) << ' ' << fmt(p.y) << ' ' << fmt(p.z) << '\n';
  }
  o << "VERTICES " << n << ' ' << 2 * n << '\n';
  for (int i = 0; i < n; ++i) o << "1 " << i << '\n';
  o << "POINT_DATA " << n << "\nSCALARS ball_id int 1\nLOOKUP_TABLE default\n";
  for (int i = 0; i < n; ++i) o << i << '\n';
  o << "SCALARS radius_m double 1\nLOOKUP_TABLE default\n";
  for (int i = 0; i < n; ++i) o << fmt(sim.radius_m(i)) << '\n';
  o << "SCALARS speed_m_per_s double 1\nLOOKUP_TABLE default\n";
  for (int i = 0; i < n; ++i) o << fmt(norm(sim.velocity_m_per_s(i))) << '\n';
  o << "SCALARS dissipated_power_W double 1\nLOOKUP_TABLE default\n";
  for (double v : pw) o << fmt(v) << '\n';
  o << "VECTORS velocity_m_per_s double\n";
  for (int i = 0; i < n; ++i) {
    const Vec3 v = sim.velocity_m_per_s(i);
    o << fmt(v.x) << ' ' << fmt(v.y) << ' ' << fmt(v.z) << '\n';
  }
  std::ofstream f(path, std::ios::trunc);
  if (!f) return Error{"cannot open " + path + " for writing"};
  f << o.str();
  f.close();
  if (!f) return Error{"error writing " + path};
  last_written_.push_back(path);
  return path;
}

Result<std::string> SnapshotWriter::write_xml(const Simulation& sim) {
  const std::string balls_path = prefix_ + "_" + std::to_string(count_) + ".vtp";
  const std::string walls_path = prefix_ + "_walls_" + std::to_string(count_) + ".vtp";
  const double t = sim.time_s();
  const int n = sim.ball_count();
  Bounds scene;
  {  // the balls
    std::vector<double> xyz, v, radius, speed;
    std::vector<std::int32_t> id;
    std::vector<std::int64_t> conn, offs;
    for (int i = 0; i < n; ++i) {
      const Vec3 p = sim.position_m(i), u = sim.velocity_m_per_s(i);
      xyz.insert(xyz.end(), {p.x, p.y, p.z});
      v.insert(v.end(), {u.x, u.y, u.z});
      radius.push_back(sim.radius_m(i));
      speed.push_back(norm(u));
      id.push_back(i);
      conn.push_back(i);
      offs.push_back(i + 1);
      scene.grow(p, sim.radius_m(i));
    }
    const std::vector<double> pw = ball_power_W(sim);
    VtpFile file;
    std::string body = "<PolyData>\n" + time_field(t) + "<Piece NumberOfPoints=\"" + std::to_string(n) +
                       "\" NumberOfVerts=\"" + std::to_string(n) +
                       "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
                       "<PointData Scalars=\"radius_m\" Vectors=\"velocity_m_per_s\">\n";
    file.array(body, "Int32", "ball_id", 1, id);
    file.array(body, "Float64", "radius_m", 1, radius);
    file.array(body, "Float64", "speed_m_per_s", 1, speed);
    file.array(body, "Float64", "dissipated_power_W", 1, pw);
    file.array(body, "Float64", "velocity_m_per_s", 3, v);
    body += "</PointData>\n<Points>\n";
    file.array(body, "Float64", "Points", 3, xyz);
    body += "</Points>\n<Verts>\n";
    file.array(body, "Int64", "connectivity", 1, conn);
    file.array(body, "Int64", "offsets", 1, offs);
    body += "</Verts>\n</Piece>\n</PolyData>\n";
    const std::string head = "<!-- milltwin dem: " + std::to_string(n) + " balls at t = " + fmt(t) +
                             " s; glyph by radius_m (scale 2: a sphere's diameter) -->\n";
    if (auto st = file.save(balls_path, head, body); !st) return Error{st.error()};
    last_written_.push_back(balls_path);
  }
  {  // the walls: every body's primitives where they are now
    Mesh m;
    std::string names;
    for (int b = 0; b < sim.body_count(); ++b)
      for (const Primitive& q : sim.body_primitives_now(b))
        if (q.kind != PrimitiveKind::plane) {
          scene.grow(q.point_m, q.radius_m);
          scene.grow(q.kind == PrimitiveKind::cylinder_inside || q.kind == PrimitiveKind::frustum ? q.point_m + q.direction * q.length_m : q.point_b_m,
                     q.kind == PrimitiveKind::capsule ? q.radius_m : 0.0);
        }
    for (int b = 0; b < sim.body_count(); ++b) {
      names += (b ? ", " : "") + std::to_string(b) + " " + sim.body_name(b);
      for (const Primitive& q : sim.body_primitives_now(b)) add_primitive(m, q, b, scene);
    }
    std::vector<double> xyz, v;
    for (const Vec3& p : m.points) {
      xyz.insert(xyz.end(), {p.x, p.y, p.z});
      v.insert(v.end(), {0.0, 0.0, 0.0});
    }
    // the surface's velocity (a turning impeller's, a moving vial's), point by point
    for (std::size_t c = 0; c < m.body.size(); ++c) {
      const std::int64_t from = c ? m.offsets[c - 1] : 0;
      for (std::int64_t k = from; k < m.offsets[c]; ++k) {
        const auto pi = static_cast<std::size_t>(m.connectivity[static_cast<std::size_t>(k)]);
        const Vec3 u = sim.body_velocity_at_m_per_s(m.body[c], m.points[pi]);
        v[3 * pi] = u.x;
        v[3 * pi + 1] = u.y;
        v[3 * pi + 2] = u.z;
      }
    }
    VtpFile file;
    const std::string np = std::to_string(m.points.size()), nc = std::to_string(m.body.size());
    std::string body = "<PolyData>\n" + time_field(t) + "<Piece NumberOfPoints=\"" + np +
                       "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"" + nc +
                       "\">\n<PointData Vectors=\"velocity_m_per_s\">\n";
    file.array(body, "Float64", "velocity_m_per_s", 3, v);
    body += "</PointData>\n<CellData Scalars=\"body_id\">\n";
    file.array(body, "Int32", "body_id", 1, m.body);
    body += "</CellData>\n<Points>\n";
    file.array(body, "Float64", "Points", 3, xyz);
    body += "</Points>\n<Polys>\n";
    file.array(body, "Int64", "connectivity", 1, m.connectivity);
    file.array(body, "Int64", "offsets", 1, m.offsets);
    body += "</Polys>\n</Piece>\n</PolyData>\n";
    const std::string head = "<!-- milltwin dem: walls at t = " + fmt(t) + " s; body_id: " + names + " -->\n";
    if (auto st = file.save(walls_path, head, body); !st) return Error{st.error()};
    last_written_.push_back(walls_path);
  }
  // The time collection, rewritten whole each time so it is complete after any snapshot.
  auto name = [](const std::string& p) { return std::filesystem::path(p).filename().string(); };
  collection_ += "<DataSet timestep=\"" + fmt(t) + "\" part=\"0\" name=\"balls\" file=\"" + name(balls_path) + "\"/>\n";
  collection_ += "<DataSet timestep=\"" + fmt(t) + "\" part=\"1\" name=\"walls\" file=\"" + name(walls_path) + "\"/>\n";
  const std::string pvd = prefix_ + ".pvd";
  std::ofstream f(pvd, std::ios::trunc);
  if (!f) return Error{"cannot open " + pvd + " for writing"};
  f << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\""
    << (std::endian::native == std::endian::little ? "LittleEndian" : "BigEndian") << "\">\n<Collection>\n"
    << collection_ << "</Collection>\n</VTKFile>\n";
  f.close();
  if (!f) return Error{"error writing " + pvd};
  if (count_ == 0) last_written_.push_back(pvd);
  return balls_path;
}

}  // namespace milltwin::dem
