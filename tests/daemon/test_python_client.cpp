// test_python_client.cpp — a Python client generated from proto/ (Debian's grpc_python_plugin,
// python3-grpcio) drives a capture on brrdfd, reads the session file with h5py while capture
// writes it (SWMR) and after, and lists the services by server reflection.
#include <catch2/catch.hpp>

#include <cstdio>

#include "daemon_fixture.hpp"

using namespace brrdf;
using namespace brrdf::test;
using Catch::Matchers::Contains;

TEST_CASE("a Python client drives a capture, h5py reads the file during and after", "[daemon][python][gige]") {
  DaemonFixture f("python", "", 30);
  const std::string command = std::string(BRRDF_TEST_PYTHON) + " " + BRRDF_PYTHON_CLIENT + " --stubs " + BRRDF_PYTHON_STUBS +
                              " --address " + f.daemon->addresses().front() +
                              " --angles 30,60,90 --grid 400:720:160 --exposures-us 1000,20000,400000 --uncalibrated --reflection-check 2>&1";
  std::FILE* pipe = popen(command.c_str(), "r");
  REQUIRE(pipe);
  std::string output;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  INFO(command << "\n" << output);
  CHECK(status == 0);
  CHECK_THAT(output, Contains("reflection lists brrdf.v1"));
  CHECK_THAT(output, Contains("state DONE"));
  CHECK_THAT(output, Contains("file: 57 frames"));           // 3 darks + 3 angles × 6 pairs × 3
  CHECK_THAT(output, Contains("read during capture (SWMR)"));
}
