#include "comm/out_folder.hpp"

#include <filesystem>

#include "comm/config.hpp"

namespace vhmmt::comm {

void checkOutFolder(const std::string& dir) {
  std::error_code ec;
  if (std::filesystem::exists(dir, ec) && !std::filesystem::is_directory(dir, ec))
    throw ConfigError(dir + ": --out names a file, not a folder");
}

}  // namespace vhmmt::comm
