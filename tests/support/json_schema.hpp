// Checks a JSON value against the dashboard's schema (web/src/contract.schema.json): the subset of
// JSON Schema (2020-12) that web/scripts/contract-types.mjs turns into the page's types — $ref to
// #/$defs, type (one or a list), properties, required, additionalProperties (false or a schema),
// items, minItems, maxItems. Any other keyword is reported as an error, so the schema cannot say
// something the check and the generated types do not both understand.
#pragma once

#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace imulab::test {

class JsonSchema {
 public:
  explicit JsonSchema(nlohmann::json root) : root_(std::move(root)) {}
  static JsonSchema load(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return JsonSchema(nlohmann::json::parse(ss.str()));
  }

  // What is wrong with `value` as a $defs/`def`, one line per place ("status.wire.bytes: ..."); empty
  // when it conforms.
  std::vector<std::string> errors(const nlohmann::json& value, const std::string& def) const {
    std::vector<std::string> out;
    check(root_.at("$defs").at(def), value, def, out);
    return out;
  }

 private:
  static bool is(const nlohmann::json& v, const std::string& type) {
    if (type == "object") return v.is_object();
    if (type == "array") return v.is_array();
    if (type == "string") return v.is_string();
    if (type == "boolean") return v.is_boolean();
    if (type == "null") return v.is_null();
    if (type == "number") return v.is_number();
    if (type == "integer") return v.is_number_integer();
    return false;
  }

  void check(const nlohmann::json& s, const nlohmann::json& v, const std::string& where,
             std::vector<std::string>& out) const {
    static const std::set<std::string> known = {
        "$schema", "$id",      "title",      "description", "$defs",
        "$ref",    "type",     "properties", "required",    "additionalProperties",
        "items",   "minItems", "maxItems"};
    for (const auto& [k, unused] : s.items())
      if (!known.contains(k)) out.push_back(where + ": the schema's keyword '" + k + "' is not understood");
    if (s.contains("$ref")) {
      const std::string ref = s["$ref"].get<std::string>();
      const std::string prefix = "#/$defs/";
      if (!ref.starts_with(prefix) || !root_["$defs"].contains(ref.substr(prefix.size()))) {
        out.push_back(where + ": $ref '" + ref + "' names no $defs entry");
        return;
      }
      check(root_["$defs"][ref.substr(prefix.size())], v, where, out);
      return;
    }
    std::vector<std::string> types;
    if (s.at("type").is_array()) {
      for (const auto& t : s["type"]) types.push_back(t.get<std::string>());
    } else {
      types.push_back(s["type"].get<std::string>());
    }
    bool matched = false;
    for (const auto& t : types) matched = matched || is(v, t);
    if (!matched) {
      out.push_back(where + ": " + v.dump().substr(0, 80) + " is not " + s["type"].dump());
      return;
    }
    if (v.is_object()) {
      const auto props = s.value("properties", nlohmann::json::object());
      for (const auto& r : s.value("required", nlohmann::json::array()))
        if (!v.contains(r.get<std::string>()))
          out.push_back(where + ": '" + r.get<std::string>() + "' is missing");
      for (const auto& [k, x] : v.items()) {
        if (props.contains(k)) {
          check(props[k], x, where + "." + k, out);
        } else if (s.contains("additionalProperties") && s["additionalProperties"].is_object()) {
          check(s["additionalProperties"], x, where + "." + k, out);
        } else if (s.value("additionalProperties", true) == false) {
          out.push_back(where + ": '" + k + "' is not in the schema");
        }
      }
    }
    if (v.is_array()) {
      if (s.contains("minItems") && v.size() < s["minItems"].get<std::size_t>())
        out.push_back(where + ": " + std::to_string(v.size()) + " items, fewer than " + s["minItems"].dump());
      if (s.contains("maxItems") && v.size() > s["maxItems"].get<std::size_t>())
        out.push_back(where + ": " + std::to_string(v.size()) + " items, more than " + s["maxItems"].dump());
      if (s.contains("items"))
        for (std::size_t i = 0; i < v.size(); ++i)
          check(s["items"], v[i], where + "[" + std::to_string(i) + "]", out);
    }
  }

  nlohmann::json root_;
};

}  // namespace imulab::test
