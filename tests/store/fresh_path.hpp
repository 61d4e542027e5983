// fresh_path.hpp — where the store tests write their files.
#pragma once

#include <filesystem>
#include <string>

namespace brrdf::store::test {

/// A fresh path in store_test_files/ under the working directory (ctest: the build dir).
inline std::filesystem::path freshPath(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::current_path() / "store_test_files";
  std::filesystem::create_directories(dir);
  const std::filesystem::path p = dir / name;
  std::filesystem::remove(p);
  return p;
}

}  // namespace brrdf::store::test
