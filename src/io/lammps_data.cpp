#include "io/lammps_data.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "core/error.hpp"
#include "core/memory.hpp"
#include "io/atomic_file.hpp"

namespace grainlab {

namespace {

std::string strip(const std::string& s) {
  const auto hash = s.find('#');
  std::string t = hash == std::string::npos ? s : s.substr(0, hash);
  const auto a = t.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const auto b = t.find_last_not_of(" \t\r");
  return t.substr(a, b - a + 1);
}

std::vector<std::string> words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> w;
  for (std::string t; in >> t;) w.push_back(t);
  return w;
}

}  // namespace

LammpsData read_lammps_data(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(Diagnostic{path, 0, 0, "", "", "no such LAMMPS data file"});
  return parse_lammps_data(in, path);
}

LammpsData parse_lammps_data(std::istream& in, const std::string& path) {
  LammpsData d;
  int line_no = 0;
  auto fail = [&](const std::string& msg) { throw InputError(Diagnostic{path, line_no, 0, "", "", msg}); };
  auto num = [&](const std::string& t) -> double {
    try {
      std::size_t used = 0;
      const double v = std::stod(t, &used);
      if (used != t.size() || !std::isfinite(v)) fail(fmt::format("'{}' is not a finite number", t));
      return v;
    } catch (const std::exception&) {
      fail(fmt::format("'{}' is not a number", t));
    }
    return 0;
  };
  auto integer = [&](const std::string& t) -> std::int64_t {
    try {
      std::size_t used = 0;
      const long long v = std::stoll(t, &used);
      if (used != t.size()) fail(fmt::format("'{}' is not an integer", t));
      return v;
    } catch (const std::exception&) {
      fail(fmt::format("'{}' is not an integer", t));
    }
    return 0;
  };
  std::string line;
  std::getline(in, line);
  ++line_no;
  d.title = line;
  std::int64_t natoms = -1, nbonds = 0;
  std::string section;
  std::size_t expect = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string raw = line;
    const std::string t = strip(line);
    if (t.empty()) continue;
    const auto w = words(t);
    if (w.empty()) continue;  // only whitespace that strip() keeps (\v, \f)
    if (expect == 0) {
      // Header keywords or a section name.
      auto count = [&](const std::string& token, std::int64_t lo, std::int64_t hi, const char* what) {
        const std::int64_t v = integer(token);
        if (v < lo || v > hi) fail(fmt::format("{} {} outside {}..{}", what, v, lo, hi));
        return v;
      };
      if (w.size() == 2 && w[1] == "atoms") {
        natoms = count(w[0], 0, std::int64_t{1} << 40, "atom count");
        // Refused before the atoms are read when their network would not fit (the spring
        // network's peak per particle measured at 10^6 particles).
        refuse_beyond_memory(Diagnostic{path, line_no, 0, "atoms", w[0], ""}, static_cast<double>(natoms), 2.0e3,
                             "the atoms", "the peak of a spring network measured for 10^6 particles");
      } else if (w.size() == 2 && w[1] == "bonds") {
        nbonds = count(w[0], 0, std::int64_t{1} << 42, "bond count");
        refuse_beyond_memory(Diagnostic{path, line_no, 0, "bonds", w[0], ""}, static_cast<double>(nbonds), 100.0, "the bonds",
                             "a bond's record, store and lists");
      }
      else if (w.size() == 3 && w[1] == "atom" && w[2] == "types") d.atom_types = static_cast<int>(count(w[0], 1, 1000000, "atom types"));
      else if (w.size() == 3 && w[1] == "bond" && w[2] == "types") d.bond_types = static_cast<int>(count(w[0], 0, 1000000, "bond types"));
      else if (w.size() == 4 && w[2] == "xlo" && w[3] == "xhi") d.lo.x() = num(w[0]), d.hi.x() = num(w[1]);
      else if (w.size() == 4 && w[2] == "ylo" && w[3] == "yhi") d.lo.y() = num(w[0]), d.hi.y() = num(w[1]);
      else if (w.size() == 4 && w[2] == "zlo" && w[3] == "zhi") d.lo.z() = num(w[0]), d.hi.z() = num(w[1]);
      else if (w.size() == 6 && w[3] == "xy") {
        if (num(w[0]) != 0 || num(w[1]) != 0 || num(w[2]) != 0) fail("triclinic boxes are not supported (xy xz yz must be 0)");
      } else if (w.size() >= 2 && w[1] == "extra") {
        // "N extra bond per atom" and the like: nothing to store
      } else if (w.size() >= 2 && (w[1] == "angles" || w[1] == "dihedrals" || w[1] == "impropers")) {
        if (integer(w[0]) != 0) fail(fmt::format("{} are not supported", w[1]));
      } else if (w.size() >= 3 && w[1] == "angle") {
      } else if (w[0] == "Masses" || w[0] == "Atoms" || w[0] == "Bonds" || w[0] == "Velocities") {
        section = w[0];
        if (section == "Atoms") {
          const auto hash = raw.find('#');
          if (hash != std::string::npos) {
            const auto s = words(raw.substr(hash + 1));
            if (!s.empty()) d.atom_style = s[0];
          }
          if (d.atom_style != "bond" && d.atom_style != "bpm/sphere" && d.atom_style != "molecular")
            fail(fmt::format("atom style '{}' is not supported (bond, molecular or bpm/sphere)", d.atom_style));
          if (natoms < 0) fail("Atoms section before the atom count");
          expect = static_cast<std::size_t>(natoms);
        } else if (section == "Masses") {
          expect = static_cast<std::size_t>(d.atom_types);
          d.masses.assign(d.atom_types, 1.0);
        } else if (section == "Bonds") {
          expect = static_cast<std::size_t>(nbonds);
        } else {
          expect = static_cast<std::size_t>(natoms);
        }
      } else {
        fail(fmt::format("unrecognised line '{}'", t));
      }
      continue;
    }
    // Inside a section.
    if (section == "Masses") {
      if (w.size() < 2) fail("Masses line needs: type mass");
      const auto type = integer(w[0]);
      if (type < 1 || type > d.atom_types) fail(fmt::format("atom type {} outside 1..{}", type, d.atom_types));
      d.masses[type - 1] = num(w[1]);
      if (!(d.masses[type - 1] > 0)) fail(fmt::format("the mass of atom type {} is {}; masses must be positive", type, w[1]));
    } else if (section == "Atoms") {
      LammpsAtom a;
      if (d.atom_style == "bpm/sphere") {
        if (w.size() != 8 && w.size() != 11) fail("bpm/sphere Atoms line needs: id molecule type diameter density x y z [ix iy iz]");
        a.id = integer(w[0]);
        a.molecule = integer(w[1]);
        a.type = static_cast<int>(integer(w[2]));
        a.diameter = num(w[3]);
        a.density = num(w[4]);
        a.x = Vec3(num(w[5]), num(w[6]), num(w[7]));
      } else {
        if (w.size() != 6 && w.size() != 9) fail("bond Atoms line needs: id molecule type x y z [ix iy iz]");
        a.id = integer(w[0]);
        a.molecule = integer(w[1]);
        a.type = static_cast<int>(integer(w[2]));
        a.x = Vec3(num(w[3]), num(w[4]), num(w[5]));
      }
      // LAMMPS writes positions inside the box (the image flags count the box lengths to unwrap
      // them); one further out than a box length is not a position of this box.
      for (int q = 0; q < 3; ++q) {
        const double L = d.hi[q] - d.lo[q];
        if (!(L > 0)) fail(fmt::format("the box's {0}lo {0}hi must come before the Atoms section, with {0}hi > {0}lo", "xyz"[q]));
        if (!(a.x[q] >= d.lo[q] - L && a.x[q] <= d.hi[q] + L))
          fail(fmt::format("atom {} lies at {} = {}, more than a box length outside the box ({} to {})", a.id, "xyz"[q], a.x[q],
                           d.lo[q], d.hi[q]));
      }
      if (d.atom_style == "bpm/sphere" && !(a.diameter > 0 && a.density > 0))
        fail(fmt::format("atom {} has diameter {} and density {}; both must be positive", a.id, a.diameter, a.density));
      if (w.size() == (d.atom_style == "bpm/sphere" ? 11u : 9u)) {
        const std::size_t o = w.size() - 3;
        const Vec3 L = d.hi - d.lo;
        a.x += Vec3(integer(w[o]) * L.x(), integer(w[o + 1]) * L.y(), integer(w[o + 2]) * L.z());
      }
      if (a.type < 1 || a.type > d.atom_types) fail(fmt::format("atom type {} outside 1..{}", a.type, d.atom_types));
      d.atoms.push_back(a);
    } else if (section == "Bonds") {
      if (w.size() != 4) fail("Bonds line needs: id type atom1 atom2");
      LammpsBond b{integer(w[0]), static_cast<int>(integer(w[1])), integer(w[2]), integer(w[3])};
      if (b.type < 1 || b.type > d.bond_types) fail(fmt::format("bond type {} outside 1..{}", b.type, d.bond_types));
      d.bonds.push_back(b);
    }
    if (--expect == 0) section.clear();
  }
  if (expect != 0) fail(fmt::format("file ends inside the {} section ({} lines missing)", section, expect));
  if (natoms >= 0 && static_cast<std::int64_t>(d.atoms.size()) != natoms)
    fail(fmt::format("header says {} atoms, the Atoms section has {}", natoms, d.atoms.size()));
  if (static_cast<std::int64_t>(d.bonds.size()) != nbonds)
    fail(fmt::format("header says {} bonds, the Bonds section has {}", nbonds, d.bonds.size()));
  // The whole file is read: what it says must be one consistent specimen.
  line_no = 0;
  if (d.atoms.empty()) fail("the file holds no atoms (an \"N atoms\" header line and an Atoms section); a specimen needs at least one");
  for (int a = 0; a < 3; ++a)
    if (!(d.hi[a] > d.lo[a]))
      fail(fmt::format("the box's {0}hi ({1}) must exceed its {0}lo ({2}): give \"{0}lo {0}hi\" in the header", "xyz"[a],
                       d.hi[a], d.lo[a]));
  std::map<std::int64_t, int> ids;
  for (const auto& a : d.atoms)
    if (!ids.emplace(a.id, 0).second) fail(fmt::format("atom id {} appears twice", a.id));
  std::map<std::pair<std::int64_t, std::int64_t>, std::int64_t> pairs;
  for (const auto& b : d.bonds) {
    if (!ids.count(b.a) || !ids.count(b.b) || b.a == b.b) fail(fmt::format("bond {} joins unknown or equal atoms {} {}", b.id, b.a, b.b));
    const auto [it, fresh] = pairs.emplace(std::minmax(b.a, b.b), b.id);
    if (!fresh) fail(fmt::format("bond {} joins atoms {} and {}, which bond {} joins already", b.id, b.a, b.b, it->second));
  }
  return d;
}

std::string lammps_data_text(const LammpsData& d) {
  std::string s = (d.title.empty() ? std::string("LAMMPS data file written by grainlab") : d.title) + "\n\n";
  s += fmt::format("{} atoms\n{} bonds\n{} atom types\n{} bond types\n\n", d.atoms.size(), d.bonds.size(),
                   d.atom_types, d.bond_types);
  s += fmt::format("{:.17g} {:.17g} xlo xhi\n{:.17g} {:.17g} ylo yhi\n{:.17g} {:.17g} zlo zhi\n", d.lo.x(), d.hi.x(),
                   d.lo.y(), d.hi.y(), d.lo.z(), d.hi.z());
  s += "\nMasses\n\n";
  for (int t = 0; t < d.atom_types; ++t)
    s += fmt::format("{} {:.17g}\n", t + 1, t < static_cast<int>(d.masses.size()) ? d.masses[t] : 1.0);
  s += "\nAtoms # bond\n\n";
  for (const auto& a : d.atoms) s += fmt::format("{} {} {} {:.17g} {:.17g} {:.17g}\n", a.id, a.molecule, a.type, a.x.x(), a.x.y(), a.x.z());
  if (!d.bonds.empty()) {
    s += "\nBonds\n\n";
    for (const auto& b : d.bonds) s += fmt::format("{} {} {} {}\n", b.id, b.type, b.a, b.b);
  }
  return s;
}

void write_lammps_data(const std::string& path, const LammpsData& d) { write_file_atomic(path, lammps_data_text(d)); }

}  // namespace grainlab
