#include "model/particles.hpp"

namespace grainlab {

Real grain_volume(Real r, int dim) { return dim == 3 ? 4.0 / 3.0 * kPi * r * r * r : kPi * r * r; }

Real grain_mass(Real r, Real rho, int dim) { return rho * grain_volume(r, dim); }

Real grain_inertia(Real mass, Real r, int dim) { return (dim == 3 ? 0.4 : 0.5) * mass * r * r; }

std::size_t ParticleStore::add(Gid id, const Vec3& pos, Real r, Real density, int dim) {
  const Real m = grain_mass(r, density, dim);
  const Real inertia_value = grain_inertia(m, r, dim);
  x.push_back(pos);
  v.push_back(Vec3::Zero());
  f.push_back(Vec3::Zero());
  radius.push_back(r);
  inv_mass.push_back(m > 0 ? 1.0 / m : 0.0);
  fix.push_back(kFixNone);
  type.push_back(0);
  mass.push_back(m);
  if (rotational) {
    w.push_back(Vec3::Zero());
    t.push_back(Vec3::Zero());
    inv_inertia.push_back(inertia_value > 0 ? 1.0 / inertia_value : 0.0);
    q.push_back(Quat::Identity());
    inertia.push_back(inertia_value);
  }
  gid.push_back(id);
  x0.push_back(pos);
  body.push_back(-1);
  return x.size() - 1;
}

std::size_t ParticleStore::add_point(Gid id, const Vec3& pos, Real r, Real m) {
  const std::size_t k = add(id, pos, r, 1.0, 3);
  mass[k] = m;
  inv_mass[k] = m > 0 ? 1.0 / m : 0.0;
  if (rotational) {
    inertia[k] = 0.0;
    inv_inertia[k] = 0.0;
  }
  fix[k] |= kFixSpin;
  return k;
}

template <class T>
static void apply_order(std::vector<T>& a, const std::vector<std::uint32_t>& order) {
  std::vector<T> b(a.size());
  for (std::size_t k = 0; k < order.size(); ++k) b[k] = a[order[k]];
  a.swap(b);
}

void ParticleStore::permute(const std::vector<std::uint32_t>& order) {
  apply_order(x, order);
  apply_order(v, order);
  apply_order(f, order);
  apply_order(radius, order);
  apply_order(inv_mass, order);
  apply_order(fix, order);
  apply_order(type, order);
  apply_order(x0, order);
  apply_order(body, order);
  apply_order(mass, order);
  apply_order(gid, order);
  if (rotational) {
    apply_order(w, order);
    apply_order(t, order);
    apply_order(inv_inertia, order);
    apply_order(q, order);
    apply_order(inertia, order);
  }
}

void ParticleStore::set_rotational(bool on) {
  if (on == rotational) return;
  rotational = on;
  const std::size_t n = on ? size() : 0;
  w.assign(n, Vec3::Zero());
  t.assign(n, Vec3::Zero());
  inv_inertia.assign(n, 0.0);
  q.assign(n, Quat::Identity());
  inertia.assign(n, 0.0);
  if (!on) {
    w.shrink_to_fit();
    t.shrink_to_fit();
    inv_inertia.shrink_to_fit();
    q.shrink_to_fit();
    inertia.shrink_to_fit();
  }
}

void ParticleStore::append_from(const ParticleStore& from, std::size_t k) {
  x.push_back(from.x[k]);
  v.push_back(from.v[k]);
  f.push_back(from.f[k]);
  radius.push_back(from.radius[k]);
  inv_mass.push_back(from.inv_mass[k]);
  fix.push_back(from.fix[k]);
  type.push_back(from.type[k]);
  mass.push_back(from.mass[k]);
  gid.push_back(from.gid[k]);
  x0.push_back(from.x0[k]);
  body.push_back(from.body[k]);
  if (rotational) {
    w.push_back(from.spin(k));
    t.push_back(from.moment(k));
    inv_inertia.push_back(from.rotational ? from.inv_inertia[k] : 0.0);
    q.push_back(from.orientation(k));
    inertia.push_back(from.moment_of_inertia(k));
  }
}

void ParticleStore::resize(std::size_t n) {
  x.resize(n, Vec3::Zero());
  v.resize(n, Vec3::Zero());
  f.resize(n, Vec3::Zero());
  radius.resize(n, 0.0);
  inv_mass.resize(n, 0.0);
  fix.resize(n, kFixNone);
  type.resize(n, 0);
  x0.resize(n, Vec3::Zero());
  body.resize(n, -1);
  mass.resize(n, 0.0);
  gid.resize(n, 0);
  if (rotational) {
    w.resize(n, Vec3::Zero());
    t.resize(n, Vec3::Zero());
    inv_inertia.resize(n, 0.0);
    q.resize(n, Quat::Identity());
    inertia.resize(n, 0.0);
  }
}

}  // namespace grainlab
