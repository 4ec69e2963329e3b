#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "detail/binary_io.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/io.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;
namespace fs = std::filesystem;

namespace {

ScaledGplvm random_model(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Matrix Y = test::random_matrix(15, 4, rng);
  const Matrix X = test::random_matrix(15, 2, rng);
  return ScaledGplvm(Y, X, {1.3, 55.5, 0.7}, test::random_positive(4, rng, 0.5, 2.0), 1e-9);
}

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_all(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

struct TempDir {
  fs::path path;
  TempDir() : path(fs::temp_directory_path() / ("gplvm_ik_io_" + std::to_string(std::random_device{}()))) {
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

}  // namespace

TEST(ModelFile, RoundTripsBitForBit) {
  TempDir dir;
  const ScaledGplvm model = random_model(1);
  const auto file = (dir.path / "m.gplvm").string();
  model.save(file);
  const ScaledGplvm back = ScaledGplvm::load(file);
  EXPECT_EQ(back.Y(), model.Y());
  EXPECT_EQ(back.X(), model.X());
  EXPECT_EQ(back.w(), model.w());
  EXPECT_EQ(back.kernel().alpha, model.kernel().alpha);
  EXPECT_EQ(back.kernel().beta, model.kernel().beta);
  EXPECT_EQ(back.kernel().gamma, model.kernel().gamma);
  EXPECT_EQ(back.jitter(), model.jitter());
  EXPECT_EQ(back.objective(), model.objective());
  const Matrix Xn = Matrix::Random(5, 2);
  EXPECT_EQ(back.predict(Xn).mean, model.predict(Xn).mean);
  EXPECT_EQ(back.predict(Xn).variance, model.predict(Xn).variance);
}

TEST(ModelFile, KeepsTheRigDescriptionAndChecksItIsText) {
  TempDir dir;
  ScaledGplvm model = random_model(5);
  EXPECT_EQ(model.rig_json(), "");
  const std::string rig = "{\"joint_names\": [\"Hips\", \"Spine\u00e9\"], \"note\": \"caf\xc3\xa9\"}";
  model.set_rig_json(rig);
  const auto file = (dir.path / "m.gplvm").string();
  model.save(file);
  EXPECT_EQ(ScaledGplvm::load(file).rig_json(), rig);
  EXPECT_EQ(model_from_bytes(model_to_bytes(model)).rig_json(), rig);
  EXPECT_THROW(model.set_rig_json(std::string("bad \xff byte")), std::invalid_argument);
  EXPECT_EQ(model.rig_json(), rig);  // a refused description leaves the old one
  // A model without one saves an empty text and reads back empty.
  EXPECT_EQ(model_from_bytes(model_to_bytes(random_model(6))).rig_json(), "");
}

TEST(ModelFile, FilesWrittenBeforeTheRigDescriptionLoadWithoutOne) {
  ScaledGplvm model = random_model(7);
  model.set_rig_json("{\"rig_format\": 1}");
  const char kind[4] = {'S', 'G', 'P', 'L'};
  const std::string payload = detail::parse_container(model_to_bytes(model), kind, "model bytes");
  const std::size_t part = 8 + model.rig_json().size();  // its length, then its text
  // Without the part: an older file, which loads as it did, with no description.
  const ScaledGplvm old = model_from_bytes(detail::container_bytes(kind, payload.substr(0, payload.size() - part)));
  EXPECT_EQ(old.rig_json(), "");
  EXPECT_EQ(old.predict(model.X()).mean, model.predict(model.X()).mean);
  // A part cut short, or of bytes that are not UTF-8, is refused (checksummed as it is).
  EXPECT_THROW(model_from_bytes(detail::container_bytes(kind, payload.substr(0, payload.size() - 3))),
               FileFormatError);
  std::string not_text = payload;
  not_text[payload.size() - 2] = '\xff';
  try {
    model_from_bytes(detail::container_bytes(kind, not_text));
    FAIL();
  } catch (const FileFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("the rig description is not UTF-8 text"), std::string::npos) << e.what();
  }
}

TEST(ModelFile, RejectsTruncatedCorruptedAndForeignFiles) {
  TempDir dir;
  const auto file = dir.path / "m.gplvm";
  random_model(2).save(file.string());
  const std::string good = read_all(file);
  const auto bad = dir.path / "bad.gplvm";
  for (size_t cut : {size_t{0}, size_t{5}, size_t{20}, good.size() / 2, good.size() - 1}) {
    write_all(bad, good.substr(0, cut));
    EXPECT_THROW(ScaledGplvm::load(bad.string()), FileFormatError) << "cut at " << cut;
  }
  std::string flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  write_all(bad, flipped);
  try {
    ScaledGplvm::load(bad.string());
    FAIL();
  } catch (const FileFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
  }
  write_all(bad, "P5\n3 3\n255\n123456789");
  EXPECT_THROW(ScaledGplvm::load(bad.string()), FileFormatError);
  std::string newer = good;
  newer[8] = 9;  // format version 9
  write_all(bad, newer);
  try {
    ScaledGplvm::load(bad.string());
    FAIL();
  } catch (const FileFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("version 9"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ScaledGplvm::load((dir.path / "missing.gplvm").string()), std::invalid_argument);
}

TEST(ModelFile, FailedSaveLeavesExistingFileIntact) {
  TempDir dir;
  const auto file = dir.path / "m.gplvm";
  random_model(3).save(file.string());
  const std::string before = read_all(file);
  fs::create_directories(dir.path / "blocker");
  // Saving onto a path that is a directory fails; the other file is untouched.
  EXPECT_ANY_THROW(random_model(4).save((dir.path / "blocker").string()));
  EXPECT_EQ(read_all(file), before);
  // Overwriting in place replaces the content atomically.
  random_model(4).save(file.string());
  EXPECT_NE(read_all(file), before);
  for (const auto& entry : fs::directory_iterator(dir.path))
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
}
