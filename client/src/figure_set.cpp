// figure_set.cpp — figures.json and the matplotlib script that draws it (figure_set.hpp).
#include "figure_set.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "brrdf/client/output.hpp"

extern char** environ;

namespace brrdf::client::report_detail {
namespace fs = std::filesystem;

std::string jsonList(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + jsonNumber(v[i]);
  return s + "]";
}

std::string jsonMatrix(const std::vector<std::vector<double>>& rows) {
  std::string s = "[";
  for (std::size_t i = 0; i < rows.size(); ++i) s += (i ? ",\n   " : "") + jsonList(rows[i]);
  return s + "]";
}

std::string jsonStrings(const std::vector<std::string>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + jsonString(v[i]);
  return s + "]";
}

std::string html(std::string_view s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string FigureSet::add(const std::string& name, const std::string& kind, const std::string& title,
                           const std::string& fields, const std::string& captionHtml) {
  names_.push_back(name);
  objects_.push_back("{\"name\": " + jsonString(name) + ", \"kind\": " + jsonString(kind) +
                     ", \"title\": " + jsonString(title) + ",\n  " + fields + "}");
  return "<figure><img src=\"" + html(name) + ".png\" alt=\"" + html(title) + "\"><figcaption><b>" + html(title) +
         ".</b> " + captionHtml + " <span class=\"formats\">Vector: <a href=\"" + html(name) + ".pdf\">PDF</a> · <a href=\"" +
         html(name) + ".svg\">SVG</a></span></figcaption></figure>\n";
}

std::string choiceScatterFields(const std::vector<std::string>& sceneNames, const std::vector<RepresentationChoice>& choices,
                                double meanTolerance) {
  std::string series;
  for (std::size_t i = 0; i < choices.size() && i < sceneNames.size(); ++i) {
    const RepresentationChoice& choice = choices[i];
    std::vector<double> bytes, meanDe;
    std::vector<std::string> names;
    for (const RepresentationScore& r : choice.scores) {
      bytes.push_back(static_cast<double>(r.bytes));
      meanDe.push_back(r.meanDeltaE);
      names.push_back(r.name);
    }
    series += std::string(series.empty() ? "" : ", ") + "{\"label\": " + jsonString(sceneNames[i] + " → " + choice.chosenName) +
              ", \"x\": " + jsonList(bytes) + ", \"y\": " + jsonList(meanDe) + ", \"names\": " + jsonStrings(names) +
              ", \"chosen\": " + (choice.chosen < choice.scores.size() ? std::to_string(choice.chosen) : std::string("null")) + "}";
  }
  return "\"panels\": [{\"label\": \"\", \"xlabel\": \"size (bytes)\", \"ylabel\": \"mean ΔE00 vs bispectral\", "
         "\"log_x\": true, \"log_y\": true, \"hline\": " + jsonNumber(meanTolerance) + ", \"floor\": 0.001, \"series\": [" + series + "]}]";
}

void FigureSet::write() const {
  const fs::path file = folder_ / dataFile_;
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << "{\"figures\": [\n";
  for (std::size_t i = 0; i < objects_.size(); ++i) out << (i ? ",\n" : "") << objects_[i];
  out << "\n]}\n";
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

fs::path FigureSet::python() {
  if (const char* env = std::getenv("BRRDF_PYTHON"); env != nullptr && *env != '\0') return env;
  return "/usr/bin/python3";
}

fs::path FigureSet::script() {
  if (const char* env = std::getenv("BRRDF_REPORT_FIGURES"); env != nullptr && *env != '\0') return env;
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (!error) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "brrdf" / "report_figures.py";
    if (fs::is_regular_file(installed, error)) return installed;
  }
  return BRRDF_REPORT_FIGURES_SCRIPT;
}

FigureSet::Drawn FigureSet::draw() const {
  const fs::path py = python(), code = script(), log = folder_ / (fs::path(dataFile_).stem().string() + ".log");
  const std::string what = py.string() + " " + code.string();
  if (!fs::is_regular_file(code)) throw std::runtime_error("report figures: the script " + code.string() + " is not there");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  std::string a0 = py.string(), a1 = code.string(), a2 = folder_.string(), a3 = dataFile_;
  char* argv[] = {a0.data(), a1.data(), a2.data(), a3.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, py.c_str(), &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0)
    throw std::runtime_error("report figures: cannot run " + py.string() + ": " + std::strerror(rc) +
                             " (the figures need Python 3 with matplotlib: Debian's python3-matplotlib; "
                             "$BRRDF_PYTHON names another interpreter)");
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw std::runtime_error("report figures: waiting for " + what + ": " + std::strerror(errno));
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::ifstream in(log);
    std::string line, complaint;
    while (std::getline(in, line))
      if (line.find("Error") != std::string::npos || line.find("report_figures:") != std::string::npos) complaint = line;
    if (complaint.empty()) complaint = WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status)) : "killed by a signal";
    throw std::runtime_error("report figures: " + what + " failed: " + complaint + " (whole output: " + log.string() +
                             "; the figures need python3-matplotlib)");
  }
  std::error_code removed;
  fs::remove(log, removed);  // kept only when the drawing failed: then it says why
  Drawn drawn;
  for (const std::string& name : names_) {
    for (const char* ext : {".png", ".pdf", ".svg"}) {
      const fs::path file = folder_ / (name + ext);
      std::error_code error;
      if (!fs::is_regular_file(file, error) || fs::file_size(file, error) == 0)
        throw std::runtime_error("report figures: " + what + " did not write " + file.string());
      (std::string_view(ext) == ".png" ? drawn.png : drawn.vector).push_back(file);
    }
  }
  return drawn;
}

}  // namespace brrdf::client::report_detail
