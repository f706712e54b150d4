// Minimal, strict option parser for lasersnap subcommands: --name VALUE, --name=VALUE,
// multi-value options (--images a b c), flags. Unknown options are usage errors (exit 2).
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace lasersnap::cli {

class ArgParser {
 public:
  ArgParser(std::string command, std::string summary);

  ArgParser& Option(const std::string& name, const std::string& value_name,
                    const std::string& help, bool required = false,
                    const std::string& default_value = "");
  // Takes every following value up to the next --option.
  ArgParser& MultiOption(const std::string& name, const std::string& value_name,
                         const std::string& help, bool required = false);
  ArgParser& Flag(const std::string& name, const std::string& help);
  // Free text printed after the options in --help.
  ArgParser& Epilog(const std::string& text);

  // Parses argv[0..argc) (the arguments after the subcommand name). Returns false when
  // --help was given (help already printed to stdout). Throws Error(kUsage).
  bool Parse(int argc, char** argv);

  bool Has(const std::string& name) const;
  std::string Get(const std::string& name) const;  // value or default
  std::vector<std::string> GetAll(const std::string& name) const;
  double GetDouble(const std::string& name) const;  // Error(kUsage) naming the option
  int GetInt(const std::string& name) const;
  std::optional<double> GetOptionalDouble(const std::string& name) const;
  std::string Help() const;

 private:
  struct Spec {
    std::string name, value_name, help, default_value;
    bool required = false, multi = false, flag = false;
  };
  const Spec* Find(const std::string& name) const;
  std::string command_, summary_, epilog_;
  std::vector<Spec> specs_;
  std::map<std::string, std::vector<std::string>> values_;
};

}  // namespace lasersnap::cli
