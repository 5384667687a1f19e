#pragma once
// "did you mean …?" for a mistyped name (a subcommand, a procedure, a
// profile): the candidate nearest by edit distance (Levenshtein's, with the
// swap of two neighbouring letters as one edit; letters compared case-blind), if it is near enough to be a slip of the
// keyboard — at most 2 edits, and fewer than half the name's length.
#include <optional>
#include <string>
#include <vector>

namespace calbench::core {

std::size_t edit_distance(const std::string& a, const std::string& b);
std::optional<std::string> nearest_name(const std::string& typed, const std::vector<std::string>& candidates);

}  // namespace calbench::core
