#include "media.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <chrono>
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
  // the interface's version is in the name: a module of another build of tandem is refused, not
  // called through a different vtable
  const auto entry = reinterpret_cast<Entry>(::dlsym(handle, "tandem_media_instance_v1"));
  if (!entry)
    throw std::runtime_error(path + " is not this tandem's video and image module (no tandem_media_instance_v1)");
  return *entry();
}

const Media& media() {
  // A failure is remembered and told again; the module is looked for anew at most every
  // kRetry (installed meanwhile), not at every frame: a module whose libraries are missing
  // would otherwise map part of them again 30 times a second on the host's thread.
  constexpr auto kRetry = std::chrono::seconds(5);
  static std::mutex mu;
  static const Media* loaded = nullptr;
  static std::string failure;
  static std::chrono::steady_clock::time_point retry_at;
  std::lock_guard<std::mutex> lock(mu);
  if (loaded) return *loaded;
  const auto now = std::chrono::steady_clock::now();
  if (!failure.empty() && now < retry_at) throw std::runtime_error(failure);
  try {
    loaded = &load_media_module(media_module_path());
  } catch (const std::exception& e) {
    failure = e.what();
    retry_at = now + kRetry;
    throw;
  }
  return *loaded;
}

}  // namespace tandem::camera
