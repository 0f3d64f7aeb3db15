// The one error type for bad user input (missing package, corrupt file, malformed JSON,
// unknown name). Raised at module edges, printed by the CLI as one line, exit code 2.
// Programmer errors are assertions (COW_ASSERT), never this.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace cow {

class Error : public std::runtime_error {
 public:
  // `where` names the file (or the option, or the item) the problem is in.
  Error(std::string where, const std::string& what)
      : std::runtime_error(where.empty() ? what : where + ": " + what), where_(std::move(where)) {}
  const std::string& where() const { return where_; }

 private:
  std::string where_;
};

inline constexpr int kUserErrorExitCode = 2;

}  // namespace cow

// Checks an invariant of the program itself; a failure is a bug in cow, not in the input.
#define COW_ASSERT(cond)                                                                    \
  do {                                                                                      \
    if (!(cond)) {                                                                          \
      std::fprintf(stderr, "cow: internal error: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
      std::abort();                                                                         \
    }                                                                                       \
  } while (0)
