#include "media.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <cstdlib>
#include <mutex>
#include <stdexcept>

namespace tandem::camera {

std::string media_module_path() {
  if (const char* p = std::getenv("TANDEM_MEDIA_MODULE"); p && *p) return p;
  char exe[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
  std::string dir = ".";
  if (n > 0) {
    const std::string path(exe, static_cast<size_t>(n));
    const size_t slash = path.rfind('/');
    if (slash != std::string::npos) dir = path.substr(0, slash);
  }
  return dir + "/tandem_media.so";
}

const Media& load_media_module(const std::string& path) {
  // never closed: the objects it makes (video inputs) live as long as their owners
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* why = ::dlerror();  // names the file
    throw std::runtime_error(std::string("cannot load the video and image module: ") + (why ? why : path.c_str()) +
                             " (TANDEM_MEDIA_MODULE names another file)");
  }
  using Entry = const Media* (*)();
  const auto entry = reinterpret_cast<Entry>(::dlsym(handle, "tandem_media_instance"));
  if (!entry) throw std::runtime_error(path + " is not tandem's video and image module (no tandem_media_instance)");
  return *entry();
}

const Media& media() {
  static std::mutex mu;
  static const Media* loaded = nullptr;  // set once loaded; a failure is tried again next call
  std::lock_guard<std::mutex> lock(mu);
  if (!loaded) loaded = &load_media_module(media_module_path());
  return *loaded;
}

}  // namespace tandem::camera
