// The TOML reader (config.hpp): lookups that collect errors with their place.
#include "milltwin/config/config.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

namespace milltwin::config {

namespace {

// Puts `value` (TOML) at dotted `path`, creating tables on the way; the reason when it cannot.
std::string set_path(toml::table& root, const std::string& path, const std::string& value_text) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = path.find('.', start);
    parts.push_back(path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  for (const auto& p : parts)
    if (p.empty()) return "--set " + path + ": malformed key";
  toml::table* t = &root;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    toml::node* n = t->get(parts[i]);
    if (!n) {
      t->insert(parts[i], toml::table{});
      n = t->get(parts[i]);
    }
    t = n->as_table();
    if (!t) return "--set " + path + ": " + parts[i] + " is not a table";
  }
  // the value as TOML (numbers, booleans, strings in quotes, arrays), else as a bare string
  try {
    toml::table parsed = toml::parse("v = " + value_text);
    t->insert_or_assign(parts.back(), std::move(*parsed.get("v")));
  } catch (const toml::parse_error&) {
    t->insert_or_assign(parts.back(), value_text);
  }
  return {};
}

// "in [lo, hi]", or "> lo" / "<= hi" where the other end is infinite (no bound there).
std::string range_text(double lo, double hi, bool lo_open, bool hi_open) {
  const bool no_lo = std::isinf(lo) && lo < 0, no_hi = std::isinf(hi) && hi > 0;
  if (no_lo && no_hi) return "a finite number";
  if (no_hi) return std::string(lo_open ? "> " : ">= ") + format_number(lo);
  if (no_lo) return std::string(hi_open ? "< " : "<= ") + format_number(hi);
  return "in " + std::string(lo_open ? "(" : "[") + format_number(lo) + ", " + format_number(hi) +
         (hi_open ? ")" : "]");
}

// A number node's value (an integer or a float); nullopt for anything else.
std::optional<double> number_of(const toml::node& n) {
  if (n.is_integer() || n.is_floating_point()) return n.value<double>();
  return std::nullopt;
}

}  // namespace

Result<toml::table> parse_text(const std::string& name, const std::string& text) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    return Error{name + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description())};
  }
}

Result<toml::table> parse_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{path + ": cannot open"};
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_text(path, ss.str());
}

Result<std::set<std::string>> apply_overrides(toml::table& t, const std::vector<std::string>& overrides) {
  std::set<std::string> keys;
  for (const auto& o : overrides) {
    const std::size_t eq = o.find('=');
    if (eq == std::string::npos || eq == 0) return Error{"--set " + o + ": expected key=value"};
    const std::string key = o.substr(0, eq);
    if (std::string e = set_path(t, key, o.substr(eq + 1)); !e.empty()) return Error{e};
    keys.insert(key);
  }
  return keys;
}

std::string format_number(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::string place(const std::string& file, const toml::node& n) {
  if (n.source().begin.line > 0) return file + ":" + std::to_string(n.source().begin.line);
  return file;
}

std::string Reader::where(const std::string& path, const toml::node* n) const {
  for (const auto& o : overridden)
    if (o == path || o.rfind(path + ".", 0) == 0) return "--set " + path;
  if (n && n->source().begin.line > 0) return file + ":" + std::to_string(n->source().begin.line) + ": " + path;
  return file + ": " + path;
}

const toml::node* Reader::get(const std::string& path) {
  known.insert(path);
  return root->at_path(path).node();
}

void Reader::fail(const std::string& path, const toml::node* n, const std::string& what) {
  failed.insert(path);
  errors.push_back(where(path, n) + " " + what);
}

void Reader::missing(const std::string& path) { errors.push_back(file + ": " + path + " is required (no default)"); }

double Reader::num(const std::string& path, double def, double lo, double hi, bool lo_open, bool hi_open,
                   bool required) {
  return opt_num(path, lo, hi, lo_open, hi_open, required).value_or(def);
}

std::optional<double> Reader::opt_num(const std::string& path, double lo, double hi, bool lo_open, bool hi_open,
                                      bool required) {
  const toml::node* n = get(path);
  if (!n) {
    if (required) missing(path);
    return std::nullopt;
  }
  const std::optional<double> v = number_of(*n);
  if (!v) {
    fail(path, n, "must be a number");
    return std::nullopt;
  }
  const bool below = lo_open ? !(*v > lo) : !(*v >= lo);
  const bool above = hi_open ? !(*v < hi) : !(*v <= hi);
  if (!std::isfinite(*v) || below || above) {
    fail(path, n, "must be " + range_text(lo, hi, lo_open, hi_open) + ", got " + format_number(*v));
    return std::nullopt;
  }
  return v;
}

std::optional<double> Reader::opt_zero_or_num(const std::string& path, double lo, double hi) {
  const toml::node* n = get(path);
  if (!n) return std::nullopt;
  const std::optional<double> v = number_of(*n);
  if (!v) {
    fail(path, n, "must be a number");
    return std::nullopt;
  }
  if (!(*v == 0 || (*v >= lo && *v <= hi))) {
    fail(path, n, "must be 0 or " + range_text(lo, hi, false, false) + ", got " + format_number(*v));
    return std::nullopt;
  }
  return v;
}

std::int64_t Reader::integer(const std::string& path, std::int64_t def, std::int64_t lo, std::int64_t hi) {
  return opt_integer(path, lo, hi).value_or(def);
}

std::optional<std::int64_t> Reader::opt_integer(const std::string& path, std::int64_t lo, std::int64_t hi) {
  const toml::node* n = get(path);
  if (!n) return std::nullopt;
  if (!n->is_integer()) {
    fail(path, n, "must be an integer");
    return std::nullopt;
  }
  const std::int64_t v = *n->value<std::int64_t>();
  if (v < lo || v > hi) {
    fail(path, n, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(v));
    return std::nullopt;
  }
  return v;
}

std::string Reader::str(const std::string& path, const std::string& def, const std::vector<std::string>& allowed,
                        bool required) {
  const std::optional<std::string> v = opt_str(path, required);
  if (!v) return def;
  if (allowed.empty()) return *v;
  std::string list;
  for (const auto& a : allowed) {
    if (a == *v) return *v;
    list += (list.empty() ? "" : ", ") + a;
  }
  fail(path, get(path), "must be one of " + list + ", got \"" + *v + "\"");
  return def;
}

std::optional<std::string> Reader::opt_str(const std::string& path, bool required) {
  const toml::node* n = get(path);
  if (!n) {
    if (required) missing(path);
    return std::nullopt;
  }
  if (!n->is_string()) {
    fail(path, n, "must be a string");
    return std::nullopt;
  }
  return *n->value<std::string>();
}

std::optional<bool> Reader::opt_bool(const std::string& path) {
  const toml::node* n = get(path);
  if (!n) return std::nullopt;
  if (!n->is_boolean()) {
    fail(path, n, "must be true or false");
    return std::nullopt;
  }
  return *n->value<bool>();
}

std::vector<double> Reader::num_array(const std::string& path, const std::vector<double>& def, double lo,
                                      double hi) {
  const toml::node* n = get(path);
  if (!n) return def;
  const toml::array* a = n->as_array();
  if (!a || a->empty()) {
    fail(path, n, "must be a non-empty array of numbers");
    return def;
  }
  std::vector<double> out;
  for (const auto& e : *a) {
    std::optional<double> v;
    if (e.is_integer() || e.is_floating_point()) v = e.value<double>();
    if (!v || !(*v >= lo && *v <= hi)) {
      fail(path, n, "elements must be numbers in [" + format_number(lo) + ", " + format_number(hi) + "]");
      return def;
    }
    out.push_back(*v);
  }
  return out;
}

std::optional<std::vector<std::string>> Reader::opt_str_array(const std::string& path) {
  const toml::node* n = get(path);
  if (!n) return std::nullopt;
  const toml::array* a = n->as_array();
  std::vector<std::string> out;
  for (std::size_t i = 0; a && i < a->size(); ++i) {
    if (!(*a)[i].is_string()) {
      a = nullptr;
      break;
    }
    out.push_back(*(*a)[i].value<std::string>());
  }
  if (!a) {
    fail(path, n, "must be an array of strings");
    return std::nullopt;
  }
  return out;
}

void Reader::range(const std::string& path, double min, double max, double& lo, double& hi) {
  const toml::node* n = get(path);
  if (!n) return;
  const toml::array* a = n->as_array();
  std::optional<double> l, h;
  if (a && a->size() == 2) {
    l = (*a)[0].value<double>();
    h = (*a)[1].value<double>();
  }
  if (!l || !h || !(*l >= min) || !(*h <= max) || !(*l < *h)) {
    fail(path, n, "must be [low, high] with " + format_number(min) + " <= low < high <= " + format_number(max));
    return;
  }
  lo = *l;
  hi = *h;
}

std::string Reader::joined() const {
  std::string all;
  for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
  return all;
}

std::map<std::string, std::string> Reader::origins() const {
  std::map<std::string, std::string> out;
  for (const auto& path : known) {
    if (failed.count(path)) continue;
    const toml::node* n = root->at_path(path).node();
    if (!n) continue;
    bool from_set = false;
    for (const auto& o : overridden) from_set = from_set || o == path || path.rfind(o + ".", 0) == 0;
    out[path] = from_set ? "--set " + path : place(file, *n);
  }
  return out;
}

void Reader::unknown(const toml::table& t, const std::string& prefix) {
  for (const auto& [k, v] : t) {
    const std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (skipped.count(path)) continue;
    bool below = false;  // keys under path were looked up: path is meant to be a table
    for (const auto& kn : known) below = below || kn.rfind(path + ".", 0) == 0;
    if (const toml::table* sub = v.as_table()) {
      if (below)
        unknown(*sub, path);
      else if (!known.count(path))  // a key looked up and found a table has had its error
        fail(path, &v, "is an unknown table");
    } else if (!known.count(path)) {
      fail(path, &v, below ? "must be a table ([" + path + "])" : "is an unknown key");
    }
  }
}

}  // namespace milltwin::config
