#include "telementor/error.hpp"

#include <utility>

namespace telementor {

namespace {

std::string config_message(const std::string& file, int line, int column, const std::string& key,
                           const std::string& problem) {
  // append(), not operator+: GCC 12 -O2/-O3 warns falsely (-Wrestrict) on the temporaries.
  std::string m = file.empty() ? std::string("<config>") : file;
  if (line > 0) {
    m.append(":").append(std::to_string(line));
    if (column > 0) m.append(":").append(std::to_string(column));
  }
  m.append(": ");
  if (!key.empty()) m.append(key).append(": ");
  return m.append(problem);
}

std::string csv_message(const std::string& file, std::size_t line, const std::string& column,
                        const std::string& problem) {
  std::string m = file;
  if (line > 0) m.append(":").append(std::to_string(line));
  m.append(": ");
  if (!column.empty()) m.append("column '").append(column).append("': ");
  return m.append(problem);
}

std::size_t non_negative(int v) noexcept { return v > 0 ? static_cast<std::size_t>(v) : 0; }

}  // namespace

InputError::InputError(const std::string& what, std::string file, std::size_t line, std::size_t column,
                       std::string field)
    : Error(what), file_(std::move(file)), line_(line), column_(column), field_(std::move(field)) {}

ConfigError::ConfigError(std::string file, int line, int column, std::string key, const std::string& problem)
    : InputError(config_message(file, line, column, key, problem), file, non_negative(line),
                 non_negative(column), key) {}

CsvError::CsvError(std::string file, std::size_t line, std::string column, const std::string& problem)
    : InputError(csv_message(file, line, column, problem), file, line, 0, column) {}

KeyFileError::KeyFileError(const std::string& what, std::string file, std::size_t line)
    : InputError(what, std::move(file), line, 0, {}) {}

IoError::IoError(const std::string& what, std::error_code code)
    : Error(code ? what + ": " + code.message() : what), code_(code) {}

int exit_code(const std::exception& e) noexcept {
  if (dynamic_cast<const UsageError*>(&e) != nullptr || dynamic_cast<const InputError*>(&e) != nullptr) return 2;
  return 1;
}

}  // namespace telementor
