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
// The file's JSON, parsed (InputError naming the file when missing or not JSON).
nlohmann::json read_specimen_json(const std::string& path);
System specimen_from_json(const nlohmann::json& j, const std::string& name);

}  // namespace grainlab
