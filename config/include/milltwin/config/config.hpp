// milltwin::config — the one reader of milltwin's TOML files (mill files, experiment files,
// settings of replay and the daemon). Every lookup checks type and range and, instead of
// stopping at the first problem, collects every error as "FILE:LINE: key what" (or
// "--set key what" for a value given on the command line, "FILE: key what" where TOML has
// no line), so a user fixes a file in one go. Unknown keys are errors too.
#pragma once

#include <toml++/toml.h>

#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "milltwin/base/result.hpp"

namespace milltwin::config {

// Parses TOML; a syntax error is "NAME:LINE: description".
Result<toml::table> parse_text(const std::string& name, const std::string& text);
Result<toml::table> parse_file(const std::string& path);  // also "PATH: cannot open"

// Applies overrides "KEY=VALUE" (dotted KEY; VALUE as TOML, else as a bare string) to t,
// creating tables on the way. The keys set, or "--set ...: why".
Result<std::set<std::string>> apply_overrides(toml::table& t, const std::vector<std::string>& overrides);

// A number as errors show it (shortest of %g style: 0.5, 1e-05).
std::string format_number(double v);

// "FILE:LINE" of a node (FILE alone when the node has no line).
std::string place(const std::string& file, const toml::node& n);

class Reader {
 public:
  Reader(std::string file, const toml::table& root, std::set<std::string> overridden = {})
      : file(std::move(file)), root(&root), overridden(std::move(overridden)) {}

  std::string file;
  const toml::table* root;
  std::set<std::string> overridden;  // keys given by --set: their errors say so
  std::set<std::string> known;       // every key looked up (check_unknown spares them)
  std::set<std::string> skipped;     // tables already reported as a whole
  std::set<std::string> failed;      // keys with an error (origins() leaves them out)
  std::vector<std::string> errors;

  // "FILE:LINE: path", "--set path" or "FILE: path".
  std::string where(const std::string& path, const toml::node* n) const;
  const toml::node* get(const std::string& path);  // marks path known
  void fail(const std::string& path, const toml::node* n, const std::string& what);
  void missing(const std::string& path);  // "FILE: path is required (no default)"

  // A finite number in [lo, hi] (open ends as asked; an infinite end means no bound there:
  // "must be > 0, got -1"); def when absent (an error when required) or bad.
  double num(const std::string& path, double def, double lo, double hi, bool lo_open, bool hi_open,
             bool required = false);
  std::optional<double> opt_num(const std::string& path, double lo, double hi, bool lo_open, bool hi_open,
                                bool required = false);
  // 0 (a switch off: "keep all", "no limit") or a finite number in [lo, hi].
  std::optional<double> opt_zero_or_num(const std::string& path, double lo, double hi);
  std::int64_t integer(const std::string& path, std::int64_t def, std::int64_t lo, std::int64_t hi);
  std::optional<std::int64_t> opt_integer(const std::string& path, std::int64_t lo, std::int64_t hi);
  // A string, one of `allowed` when that is not empty.
  std::string str(const std::string& path, const std::string& def, const std::vector<std::string>& allowed,
                  bool required = false);
  std::optional<std::string> opt_str(const std::string& path, bool required = false);
  std::optional<bool> opt_bool(const std::string& path);
  std::vector<double> num_array(const std::string& path, const std::vector<double>& def, double lo, double hi);
  std::optional<std::vector<std::string>> opt_str_array(const std::string& path);
  // [low, high] with min <= low < high <= max; lo and hi untouched when absent or bad.
  void range(const std::string& path, double min, double max, double& lo, double& hi);

  // Every key and table of root that no lookup asked for: "is an unknown key" / "table"
  // ("must be a table" for a plain value where the keys below it were looked up).
  void check_unknown() { unknown(*root, ""); }
  // "FILE:LINE" (FILE where TOML has no line, "--set KEY" for an override) of every key
  // looked up that the file sets and that passed, so checks across keys can name where.
  std::map<std::string, std::string> origins() const;
  bool ok() const { return errors.empty(); }
  std::string joined() const;  // the errors, one a line

 private:
  void unknown(const toml::table& t, const std::string& prefix);
};

}  // namespace milltwin::config
