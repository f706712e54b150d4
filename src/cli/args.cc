#include "args.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "lasersnap/core/error.h"

namespace lasersnap::cli {

ArgParser::ArgParser(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

ArgParser& ArgParser::Option(const std::string& name, const std::string& value_name,
                             const std::string& help, bool required,
                             const std::string& default_value) {
  specs_.push_back({name, value_name, help, default_value, required, false, false});
  return *this;
}
ArgParser& ArgParser::MultiOption(const std::string& name, const std::string& value_name,
                                  const std::string& help, bool required) {
  specs_.push_back({name, value_name, help, "", required, true, false});
  return *this;
}
ArgParser& ArgParser::Flag(const std::string& name, const std::string& help) {
  specs_.push_back({name, "", help, "", false, false, true});
  return *this;
}
ArgParser& ArgParser::Epilog(const std::string& text) {
  epilog_ = text;
  return *this;
}

const ArgParser::Spec* ArgParser::Find(const std::string& name) const {
  for (const Spec& s : specs_) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

bool ArgParser::Parse(int argc, char** argv) {
  const std::string hint = "; see 'lasersnap " + command_ + " --help'";
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(Help().c_str(), stdout);
      return false;
    }
    if (arg.rfind("--", 0) != 0) ThrowUsage("unexpected argument '" + arg + "'" + hint);
    std::string name = arg.substr(2);
    std::optional<std::string> inline_value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const Spec* spec = Find(name);
    if (spec == nullptr) ThrowUsage("unknown option '--" + name + "'" + hint);
    if (values_.count(name) && !spec->multi) ThrowUsage("option '--" + name + "' given twice");
    std::vector<std::string>& vals = values_[name];
    if (spec->flag) {
      if (inline_value) ThrowUsage("option '--" + name + "' takes no value");
      continue;
    }
    if (inline_value) {
      vals.push_back(*inline_value);
    } else {
      while (i + 1 < argc && std::string(argv[i + 1]).rfind("--", 0) != 0) {
        vals.push_back(argv[++i]);
        if (!spec->multi) break;
      }
    }
    if (vals.empty()) {
      ThrowUsage("option '--" + name + "' needs a value (" + spec->value_name + ")" + hint);
    }
  }
  for (const Spec& s : specs_) {
    if (s.required && !values_.count(s.name)) {
      ThrowUsage("missing required option '--" + s.name + " " + s.value_name + "'" + hint);
    }
  }
  return true;
}

bool ArgParser::Has(const std::string& name) const { return values_.count(name) > 0; }

std::string ArgParser::Get(const std::string& name) const {
  auto it = values_.find(name);
  if (it != values_.end() && !it->second.empty()) return it->second.front();
  const Spec* spec = Find(name);
  return spec ? spec->default_value : std::string();
}

std::vector<std::string> ArgParser::GetAll(const std::string& name) const {
  auto it = values_.find(name);
  return it == values_.end() ? std::vector<std::string>{} : it->second;
}

double ArgParser::GetDouble(const std::string& name) const {
  const std::string text = Get(name);
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size() || !std::isfinite(v)) throw std::invalid_argument(text);
    return v;
  } catch (const std::exception&) {
    ThrowUsage("option '--" + name + "' needs a number, got '" + text + "'");
  }
}

int ArgParser::GetInt(const std::string& name) const {
  const std::string text = Get(name);
  try {
    size_t used = 0;
    const long v = std::stol(text, &used);
    if (used != text.size() || v < -1000000000L || v > 1000000000L) throw std::invalid_argument(text);
    return static_cast<int>(v);
  } catch (const std::exception&) {
    ThrowUsage("option '--" + name + "' needs a whole number, got '" + text + "'");
  }
}

std::optional<double> ArgParser::GetOptionalDouble(const std::string& name) const {
  if (!Has(name)) return std::nullopt;
  return GetDouble(name);
}

std::string ArgParser::Help() const {
  std::ostringstream out;
  out << "usage: lasersnap " << command_;
  for (const Spec& s : specs_) {
    if (s.required) out << " --" << s.name << " " << s.value_name << (s.multi ? "..." : "");
  }
  out << " [options]\n\n" << summary_ << "\n\noptions:\n";
  for (const Spec& s : specs_) {
    std::string left = "  --" + s.name + (s.flag ? "" : " " + s.value_name + (s.multi ? "..." : ""));
    if (left.size() < 30) left.resize(30, ' ');
    else left += "\n" + std::string(30, ' ');
    out << left << s.help;
    if (s.required) out << " (required)";
    if (!s.default_value.empty()) out << " [default: " << s.default_value << "]";
    out << "\n";
  }
  out << "  --help                      show this help\n";
  if (!epilog_.empty()) out << "\n" << epilog_ << "\n";
  return out.str();
}

}  // namespace lasersnap::cli
