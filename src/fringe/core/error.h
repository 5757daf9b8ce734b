// Errors and argument checks.
//
// Caller mistakes (bad files, bad keys, bad values) throw a subclass of fringe::Error whose
// message names the file, key or image and what was expected. Per-pixel failures never
// throw: they go into validity masks.
//
//   FRINGE_CHECK(width > 0) << "calibration.json: camera.width";
//   FRINGE_CHECK_EQ(img.cols, cols) << "image 3 (img_003.png): width";
//   FRINGE_THROW(FormatError) << path << ": not a PNG, TIFF or BMP image";
//
// The message is the streamed text followed by the failed condition and, for the
// comparison forms, both values: "image 3 (img_003.png): width: expected img.cols == cols
// (640 vs 1280)".
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace fringe {

/// Base of every error fringe throws on caller mistakes.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A value, option or argument is out of its valid range or inconsistent with another.
class InvalidArgumentError : public Error {
 public:
  using Error::Error;
};

/// A file cannot be opened, read or written.
class IoError : public Error {
 public:
  using Error::Error;
};

/// A file was read but its content is not what the format defines (JSON keys, image data).
class FormatError : public Error {
 public:
  using Error::Error;
};

/// For IsValid(std::string* why): stores `message` in `why` (when not null) and returns false.
///   if (width <= 0) return Fail(why, "width must be > 0");
inline bool Fail(std::string* why, std::string message) {
  if (why != nullptr) *why = std::move(message);
  return false;
}

/// A number as IsValid messages show it: the shortest ostream text ("1.5", "-1", "1e-05").
inline std::string FormatNumber(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

namespace internal {

/// Collects a message and throws `E` when the full expression ends.
template <typename E>
class ErrorStream {
 public:
  ErrorStream(const char* condition, std::string values)
      : condition_(condition), values_(std::move(values)) {}
  ErrorStream(const ErrorStream&) = delete;
  ErrorStream& operator=(const ErrorStream&) = delete;

  template <typename T>
  ErrorStream& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

  [[noreturn]] ~ErrorStream() noexcept(false) {
    std::string message = stream_.str();
    if (condition_ != nullptr) {
      message += message.empty() ? "expected " : ": expected ";
      message += condition_;
      if (!values_.empty()) message += " (" + values_ + ")";
    }
    throw E(message);
  }

 private:
  const char* condition_;
  std::string values_;
  std::ostringstream stream_;
};

template <typename A, typename B>
std::string FormatValues(const A& a, const B& b) {
  std::ostringstream s;
  s << a << " vs " << b;
  return s.str();
}

}  // namespace internal
}  // namespace fringe

// The switch wrapper makes the macros safe inside un-braced if/else.
#define FRINGE_CHECK_AS(ErrorType, condition) \
  switch (0)                                  \
  case 0:                                     \
  default:                                    \
    if (condition) {                          \
    } else                                    \
      ::fringe::internal::ErrorStream<ErrorType>(#condition, std::string())

#define FRINGE_CHECK(condition) FRINGE_CHECK_AS(::fringe::InvalidArgumentError, condition)

#define FRINGE_CHECK_OP_AS(ErrorType, op, a, b)                                                    \
  switch (0)                                                                                       \
  case 0:                                                                                          \
  default:                                                                                         \
    if (const auto fringe_ab_ = std::make_pair((a), (b)); fringe_ab_.first op fringe_ab_.second) { \
    } else                                                                                         \
      ::fringe::internal::ErrorStream<ErrorType>(                                                  \
          #a " " #op " " #b,                                                                       \
          ::fringe::internal::FormatValues(fringe_ab_.first, fringe_ab_.second))

#define FRINGE_CHECK_EQ(a, b) FRINGE_CHECK_OP_AS(::fringe::InvalidArgumentError, ==, a, b)
#define FRINGE_CHECK_NE(a, b) FRINGE_CHECK_OP_AS(::fringe::InvalidArgumentError, !=, a, b)
#define FRINGE_CHECK_LT(a, b) FRINGE_CHECK_OP_AS(::fringe::InvalidArgumentError, <, a, b)
#define FRINGE_CHECK_LE(a, b) FRINGE_CHECK_OP_AS(::fringe::InvalidArgumentError, <=, a, b)
#define FRINGE_CHECK_GT(a, b) FRINGE_CHECK_OP_AS(::fringe::InvalidArgumentError, >, a, b)
#define FRINGE_CHECK_GE(a, b) FRINGE_CHECK_OP_AS(::fringe::InvalidArgumentError, >=, a, b)

/// Throws `ErrorType` with the streamed message: FRINGE_THROW(IoError) << path << ": ...".
#define FRINGE_THROW(ErrorType) ::fringe::internal::ErrorStream<ErrorType>(nullptr, std::string())
