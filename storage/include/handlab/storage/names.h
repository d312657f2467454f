#pragma once
// States and kinds as types: each an enum class with one table of the names it is stored and
// answered by, converted at the edges (a row read, a request decoded, an answer encoded).
#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace handlab::storage {

template <class E, std::size_t N>
struct Names {
  std::array<std::string_view, N> names;  // in the enum's order
  std::string operator()(E e) const { return std::string(names[static_cast<std::size_t>(e)]); }
  // The value named `name`; nullopt for a name that is none of them.
  std::optional<E> parse(std::string_view name) const {
    for (std::size_t i = 0; i < N; ++i)
      if (names[i] == name) return static_cast<E>(i);
    return std::nullopt;
  }
};

}  // namespace handlab::storage
