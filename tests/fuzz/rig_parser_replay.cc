// Replay driver for rig_parser_fuzz.cc, built with any compiler (ctest fuzz/rig_parser_replay):
// feeds every file of the seed corpus, then deterministic mutations of them (byte flips,
// insertions of YAML tokens, truncations, splices) through LLVMFuzzerTestOneInput.
//
//   fuzz_rig_parser_replay CORPUS_DIR [MUTATIONS] [SEED]   replay + mutate
//   fuzz_rig_parser_replay FILE...                          replay single inputs (crash repro)
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

std::string ReadFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The input being run, dumped to CRASH_FILE when the entry point crashes or aborts so that the
// finding can be replayed and added to the corpus.
const std::string* g_current = nullptr;
std::string g_crash_file;

extern "C" void DumpCurrentInput(int sig) {
  if (g_current != nullptr) {
    const int fd = ::open(g_crash_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ssize_t ignored = ::write(fd, g_current->data(), g_current->size());
      (void)ignored;
      ::close(fd);
    }
    const char msg[] = "rig_parser_replay: crashing input written to ";
    ssize_t ignored = ::write(2, msg, sizeof(msg) - 1);
    ignored = ::write(2, g_crash_file.data(), g_crash_file.size());
    ignored = ::write(2, "\n", 1);
    (void)ignored;
  }
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

void Run(const std::string& input) {
  g_current = &input;
  LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(input.data()), input.size());
  g_current = nullptr;
}

const char* const kTokens[] = {":", " ", "\n", "[", "]", "{", "}", ",", "-", "- ", "\"", "'", "#",
                               "!!opencv-matrix", "rows: ", "cols: ", "dt: ", "data: ", ".nan",
                               ".inf", "-.inf", "1e308", "1e999", "0", "-1", "3", "99999999999",
                               "%YAML:1.0\n", "---\n", "...\n", "   ", "\t", "\\", "&a", "*a",
                               "image_width: ", "camera_matrix: ", "raster:\n", "laser_planes: ",
                               "turntable:\n", "elevation_angles_deg: ", "<?xml", "\xEF\xBB\xBF"};

std::string Mutate(const std::vector<std::string>& corpus, std::mt19937& rng) {
  auto pick = [&](size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(rng); };
  std::string s = corpus[pick(corpus.size())];
  const int edits = 1 + static_cast<int>(pick(4));
  for (int e = 0; e < edits; ++e) {
    switch (pick(6)) {
      case 0:  // flip a byte
        if (!s.empty()) s[pick(s.size())] = static_cast<char>(pick(256));
        break;
      case 1:  // insert a YAML token
        s.insert(s.empty() ? 0 : pick(s.size() + 1), kTokens[pick(std::size(kTokens))]);
        break;
      case 2:  // truncate
        if (!s.empty()) s.resize(pick(s.size() + 1));
        break;
      case 3: {  // delete a range
        if (s.empty()) break;
        const size_t at = pick(s.size());
        s.erase(at, 1 + pick(std::min<size_t>(32, s.size() - at)));
        break;
      }
      case 4: {  // splice with another corpus file
        const std::string& other = corpus[pick(corpus.size())];
        const size_t cut = s.empty() ? 0 : pick(s.size() + 1);
        const size_t from = other.empty() ? 0 : pick(other.size() + 1);
        s = s.substr(0, cut) + other.substr(from);
        break;
      }
      default: {  // duplicate a line
        if (s.empty()) break;
        const size_t a = s.rfind('\n', pick(s.size()));
        const size_t start = a == std::string::npos ? 0 : a + 1;
        const size_t end = std::min(s.size(), s.find('\n', start) + 1);
        s.insert(end, s.substr(start, end - start));
        break;
      }
    }
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR [MUTATIONS] [SEED] | FILE...\n", argv[0]);
    return 2;
  }
  g_crash_file = (fs::temp_directory_path() / "rig_parser_crash.yml").string();
  for (int sig : {SIGABRT, SIGSEGV, SIGBUS, SIGFPE, SIGILL}) std::signal(sig, DumpCurrentInput);
  if (!fs::is_directory(argv[1])) {
    for (int i = 1; i < argc; ++i) Run(ReadFile(argv[i]));
    std::printf("replayed %d file(s)\n", argc - 1);
    return 0;
  }
  const long mutations = argc > 2 ? std::atol(argv[2]) : 3000;
  const unsigned seed = argc > 3 ? static_cast<unsigned>(std::atol(argv[3])) : 20261213u;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(argv[1])) {
    if (e.is_regular_file()) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    std::fprintf(stderr, "no seed files in %s\n", argv[1]);
    return 1;
  }
  std::vector<std::string> corpus;
  for (const auto& f : files) corpus.push_back(ReadFile(f));
  const auto start = std::chrono::steady_clock::now();
  for (const std::string& input : corpus) Run(input);
  // Large seeds (stack-depth crashers) are replayed but not mutated: keeps the run short.
  std::vector<std::string> small;
  for (const std::string& input : corpus) {
    if (input.size() <= 16384) small.push_back(input);
  }
  if (small.empty()) small = corpus;
  std::mt19937 rng(seed);
  for (long i = 0; i < mutations; ++i) Run(Mutate(small, rng));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("rig_parser_replay: %zu seed files + %ld mutations in %.2f s, no finding\n", corpus.size(),
              mutations, seconds);
  return 0;
}
