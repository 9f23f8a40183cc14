#pragma once
// The specimen file: the complete mechanical state of a specimen that material genesis made
// (particles, box, walls, the pair law for new contacts, and every bonded interface with its
// state), so that a later run (a lab test) loads exactly that specimen. JSON, every number
// written so that it reads back bit for bit; written atomically (complete or absent).
// See docs/outputs.md, "specimen.json".
#include <nlohmann/json.hpp>
#include <string>

#include "physics/system.hpp"

namespace grainlab {

inline constexpr const char* kSpecimenFormat = "grainlab-specimen";
inline constexpr int kSpecimenVersion = 2;  // 2: flat-joint elements' shear force and moment along the frame (t1, t2)

nlohmann::json specimen_json(const System& sys, const nlohmann::json& meta);
void write_specimen(const std::string& path, const System& sys, const nlohmann::json& meta);
// Throws InputError naming the file for a missing, malformed or incompatible file.
System read_specimen(const std::string& path, nlohmann::json* meta = nullptr);
// The file's JSON, parsed and validated (check_specimen_json; InputError naming the file when
// missing, a directory, not JSON or not a valid specimen).
nlohmann::json read_specimen_json(const std::string& path);
// The same for a specimen file's text (`name` for the messages).
nlohmann::json parse_specimen_text(const std::string& text, const std::string& name);
// Validates the file's JSON (check_specimen_json), then builds the system.
System specimen_from_json(const nlohmann::json& j, const std::string& name);
// InputError with every problem (up to a cap) of a specimen file's JSON: its format and version,
// every member present with its type, each number finite and in its range (radii, masses and
// inertias positive, local damping as the scenario's, each law's parameters as the scenario keys
// they came from), the grain ids unique and every interface and contact end naming one of them,
// no interface joining a grain to itself or the same two grains twice, particles inside the box,
// each interface state of its law's size. Nothing is converted before this has passed.
void check_specimen_json(const nlohmann::json& j, const std::string& file);

}  // namespace grainlab
