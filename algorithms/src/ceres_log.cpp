#include "ceres_log.h"

#include <glog/logging.h>

#include <mutex>

#include "aptk/core/error.h"

namespace aptk::detail {

namespace {

thread_local std::string* ceres_log = nullptr;

class CeresLogSink : public google::LogSink {
 public:
  void send(google::LogSeverity severity, const char*, const char* base_filename, int line, const struct ::tm*,
            const char* message, std::size_t length) override {
    if (!ceres_log || severity < google::GLOG_WARNING) return;
    if (!ceres_log->empty()) *ceres_log += "; ";
    *ceres_log += concat("ceres ", base_filename, ":", line, ": ", std::string(message, length));
  }
};

}  // namespace

void quiet_ceres() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (!google::IsGoogleLoggingInitialized()) google::InitGoogleLogging("aptk");
    FLAGS_logtostderr = false;
    FLAGS_alsologtostderr = false;
    FLAGS_stderrthreshold = google::GLOG_FATAL;
    FLAGS_minloglevel = google::GLOG_WARNING;
    for (int s = google::GLOG_INFO; s < google::NUM_SEVERITIES; ++s) google::SetLogDestination(s, "");  // no log files
    static CeresLogSink sink;
    google::AddLogSink(&sink);
  });
}

CeresLogCapture::CeresLogCapture(std::string* message) : previous_(ceres_log) { ceres_log = message; }
CeresLogCapture::~CeresLogCapture() { ceres_log = previous_; }

}  // namespace aptk::detail
