#pragma once
// Typed exceptions for bad input and broken preconditions. Messages are one line and
// name the source (file), the field and the problem.

#include <stdexcept>
#include <string>

namespace treekit {

// Base of every error treekit throws for bad input.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A tree that violates the model's invariants (see validate.h).
class InvalidTree : public Error {
 public:
  using Error::Error;
};

// A file that cannot be read: truncated, foreign, corrupt, or with a bad field.
class FileError : public Error {
 public:
  using Error::Error;
};

// Parameters out of their documented range.
class InvalidParameter : public Error {
 public:
  using Error::Error;
};

// Long work stopped on request (Ctrl-C).
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled") {}
};

}  // namespace treekit
