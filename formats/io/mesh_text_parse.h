// Small tokenizer helpers shared by the text mesh readers (OBJ, ASCII PLY, ASCII STL).
#pragma once

#include <charconv>
#include <cstdint>
#include <string_view>

namespace sokudo::text {

inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

inline void skip_space(std::string_view& s) {
  size_t i = 0;
  while (i < s.size() && is_space(s[i])) ++i;
  s.remove_prefix(i);
}

// Next whitespace-separated token (empty at the end of the line).
inline std::string_view token(std::string_view& s) {
  skip_space(s);
  size_t i = 0;
  while (i < s.size() && !is_space(s[i])) ++i;
  std::string_view t = s.substr(0, i);
  s.remove_prefix(i);
  return t;
}

// Parses a whole token as a number (a leading '+' allowed); false when it is not one.
template <typename T>
bool parse_number(std::string_view t, T& v) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  if (t.empty()) return false;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

}  // namespace sokudo::text
