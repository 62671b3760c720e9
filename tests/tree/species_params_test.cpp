#include "treekit/tree/species_params.h"

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

const std::string kReference = std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn/";

// A species file in a fresh temporary folder.
class SpeciesFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("treekit_species_test_" + std::to_string(::getpid()) + "_" +
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path write(const std::string& name, const std::string& text) {
    const auto path = dir_ / name;
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  static std::string xml_with(const std::string& params) {
    return "<?xml version='1.0'?>\n<arbaro><species name='test'>\n" + params + "</species></arbaro>\n";
  }
  // The error message load_species_params gives, or "" if it loads.
  template <class E>
  std::string error_of(const std::filesystem::path& path) {
    try {
      load_species_params(path);
    } catch (const E& e) {
      return e.what();
    }
    return "";
  }

  std::filesystem::path dir_;
};

TEST(SpeciesParams, NumberTooLargeForADoubleIsAFileError) {
  EXPECT_THROW(species_params_from_json(R"({"Scale": 1e999})", "big.json"), FileError);
}

TEST(SpeciesParams, BundledPresetsAreTheFourSpecies) {
  const auto names = bundled_species();
  for (const char* name : {"black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"})
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << name;
  EXPECT_TRUE(std::is_sorted(names.begin(), names.end()));
  for (const auto& name : names) EXPECT_EQ(bundled_species_params(name).name, name);
}

TEST(SpeciesParams, UnknownBundledSpeciesListsTheKnownOnes) {
  try {
    bundled_species_params("baobab");
    FAIL() << "no exception";
  } catch (const InvalidParameter& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown species 'baobab' (known: black_tupelo, ca_black_oak"));
  }
}

TEST(SpeciesParams, PresetsUseThePapersValuesWhereSourcesDisagree) {
  const WeberPennParams willow = bundled_species_params("weeping_willow");
  EXPECT_EQ(willow.leaves, 15.0f);
  EXPECT_EQ(willow.attraction_up, -3.0f);
  EXPECT_EQ(willow.level[3].branches, 300.0f);
  const WeberPennParams oak = bundled_species_params("ca_black_oak");
  EXPECT_EQ(oak.level[2].curve_v, -30.0f);
  EXPECT_EQ(oak.level[2].taper, 1.0f);
  EXPECT_EQ(oak.level[2].curve, 0.0f);
  EXPECT_EQ(oak.level[0].taper, 1.0f);
  EXPECT_EQ(bundled_species_params("black_tupelo").level[0].taper, 1.0f);
}

TEST(SpeciesParams, PresetsMatchTheReferenceFilesElsewhere) {
  // Apart from the disputed cells, a preset and its Arbaro file describe the same species.
  // The Arbaro file also means Arbaro's defaults for what it leaves out (LeafBend 0.3, ...)
  // and Arbaro's semantics; the paper's parameters are the same.
  const auto paper_part = [](WeberPennParams p, const WeberPennParams& preset) {
    p.semantics = preset.semantics;
    p.smooth = preset.smooth;
    p.leaf.bend = preset.leaf.bend;
    p.leaf.stem_length = preset.leaf.stem_length;
    for (std::size_t n = 0; n < 4; ++n) {
      p.level[n].branch_dist = preset.level[n].branch_dist;
      if (int(n) >= p.levels) p.level[n] = preset.level[n];  // a level the species never grows
    }
    return p;
  };
  WeberPennParams from_xml = load_species_params(kReference + "quaking_aspen.xml");
  const WeberPennParams preset = bundled_species_params("quaking_aspen");
  EXPECT_EQ(from_xml.semantics, SpeciesSemantics::Arbaro);
  EXPECT_EQ(from_xml.leaf.bend, 0.3f);
  EXPECT_EQ(from_xml.leaf.stem_length, 0.5f);
  EXPECT_EQ(species_params_to_json(paper_part(from_xml, preset)), species_params_to_json(preset));
  EXPECT_EQ(paper_part(from_xml, preset), preset);
  from_xml = load_species_params(kReference + "black_tupelo.xml");
  EXPECT_EQ(from_xml.level[0].taper, 1.1f);  // the file's own value is kept when loading it
  from_xml.level[0].taper = 1.0f;
  EXPECT_EQ(paper_part(from_xml, bundled_species_params("black_tupelo")), bundled_species_params("black_tupelo"));
}

TEST(SpeciesParams, ArbaroXmlMeansArbarosDefaultsForWhatItLeavesOut) {
  const WeberPennParams p = species_params_from_arbaro_xml(
      "<arbaro><species name='bare'><param name='Levels' value='2'/></species></arbaro>", "bare.xml");
  EXPECT_EQ(p.semantics, SpeciesSemantics::Arbaro);
  EXPECT_EQ(p.levels, 2);
  EXPECT_EQ(p.ratio, 0.05f);  // the paper's presets here default to 0.015
  EXPECT_EQ(p.ratio_power, 1.0f);
  EXPECT_EQ(p.base_size, 0.25f);
  EXPECT_EQ(p.flare, 0.5f);
  EXPECT_EQ(p.smooth, 0.5f);
  EXPECT_EQ(p.leaf.bend, 0.3f);
  EXPECT_EQ(p.leaf.stem_length, 0.5f);
  EXPECT_EQ(p.level[0].branches, 1.0f);
  EXPECT_EQ(p.level[1].branches, 10.0f);
  EXPECT_EQ(p.level[2].branches, 5.0f);
  EXPECT_EQ(p.level[0].branch_dist, 0.0f);
  EXPECT_EQ(p.level[1].branch_dist, 1.0f);
  EXPECT_EQ(p.level[1].down_angle, 30.0f);
  EXPECT_EQ(p.level[1].rotate, 120.0f);
  EXPECT_EQ(p.level[2].curve_res, 1);
  // JSON keeps the paper's defaults unless it asks for Arbaro's.
  const WeberPennParams paper = species_params_from_json(R"({"params": {"Levels": 2}})");
  EXPECT_EQ(paper.semantics, SpeciesSemantics::WeberPenn);
  EXPECT_EQ(paper.leaf.bend, 0.0f);
  EXPECT_EQ(paper.ratio, 0.015f);
  const WeberPennParams asked = species_params_from_json(R"({"semantics": "arbaro", "params": {"Levels": 2}})");
  WeberPennParams expected = p;
  expected.name = "";
  EXPECT_EQ(asked, expected);
  EXPECT_THROW(species_params_from_json(R"({"semantics": "povray", "params": {}})", "x.json"), FileError);
}

TEST(SpeciesParams, EveryParameterArbaroDefinesIsHonoured) {
  // Arbaro 1.9's parameter table (Params.java): each name, set in a file to a value unlike
  // its default, changes what is read. None is accepted and dropped.
  std::vector<std::string> names = {
      "Levels",     "Scale",      "ScaleV",         "0BaseSplits",   "Ratio",          "RatioPower", "Shape",
      "BaseSize",   "Flare",      "Lobes",          "LobeDepth",     "Leaves",         "LeafShape",  "LeafScale",
      "LeafScaleX", "LeafBend",   "LeafStemLen",    "LeafDistrib",   "LeafQuality",    "Smooth",     "AttractionUp",
      "PruneRatio", "PruneWidth", "PruneWidthPeak", "PrunePowerLow", "PrunePowerHigh", "0Scale",     "0ScaleV"};
  for (const char* level :
       {"Length", "LengthV", "Taper", "SegSplits", "SplitAngle", "SplitAngleV", "CurveRes", "Curve", "CurveV",
        "CurveBack", "DownAngle", "DownAngleV", "Rotate", "RotateV", "Branches", "BranchDist"})
    for (int n = 0; n < 4; ++n) names.push_back(std::to_string(n) + level);
  const WeberPennParams defaults = arbaro_default_params();
  for (const std::string& name : names) {
    // 0.75 is in range for every parameter, and not a default; integers take 2.
    const bool integer = name == "Levels" || name == "0BaseSplits" || name == "Shape" || name == "Lobes" ||
                         name == "LeafDistrib" || name.ends_with("CurveRes") || name.ends_with("Branches") ||
                         name == "Leaves";
    const std::string value = name == "LeafShape" ? "square" : (integer ? "2" : "0.75");
    const std::string xml =
        "<arbaro><species name='one'><param name='" + name + "' value='" + value + "'/></species></arbaro>";
    WeberPennParams read = species_params_from_arbaro_xml(xml, name);
    read.name = defaults.name;
    EXPECT_NE(read, defaults) << name << " was read but not kept";
  }
  EXPECT_EQ(species_params_from_arbaro_xml(
                "<arbaro><species name='a'><param name='Species' value='rush'/></species></arbaro>")
                .name,
            "rush");
}

TEST(SpeciesParams, ArbaroSemanticsRoundTripThroughJson) {
  WeberPennParams p = species_params_from_arbaro_xml(
      "<arbaro><species name='clump'><param name='0Branches' value='19'/>"
      "<param name='0BranchDist' value='0.05'/><param name='LeafBend' value='0.6'/></species></arbaro>");
  const std::string json = species_params_to_json(p);
  EXPECT_THAT(json, HasSubstr("\"semantics\": \"arbaro\""));
  EXPECT_EQ(species_params_from_json(json, "round trip"), p);
  EXPECT_THAT(species_params_to_json(bundled_species_params("black_tupelo")), Not(HasSubstr("semantics")));
}

TEST(SpeciesParams, APlantNeedsOneStemAtLeast) {
  try {
    species_params_from_json(R"({"params": {"0Branches": 0}})", "none.json");
    FAIL() << "no exception";
  } catch (const InvalidParameter& e) {
    EXPECT_STREQ(e.what(), "none.json: param 0Branches: value 0 is outside [1, 10000]");
  }
}

TEST(SpeciesParams, ReferenceXmlLoadsWithBothQuoteStylesAndArbaroExtras) {
  const WeberPennParams tupelo = load_species_params(kReference + "black_tupelo.xml");  // double quotes
  EXPECT_EQ(tupelo.name, "black_tupelo");
  EXPECT_EQ(tupelo.shape, 4);
  EXPECT_EQ(tupelo.levels, 4);
  EXPECT_FLOAT_EQ(tupelo.scale, 23.0f);
  EXPECT_FLOAT_EQ(tupelo.level[1].down_angle_v, -40.0f);
  EXPECT_EQ(tupelo.level[3].curve_res, 1);
  const WeberPennParams willow = load_species_params(kReference + "weeping_willow.xml");  // single quotes
  EXPECT_EQ(willow.name, "weeping_willow");
  EXPECT_FLOAT_EQ(willow.level[1].rotate, -120.0f);
  EXPECT_EQ(willow.leaf_shape, 0);  // Arbaro's 'disc2'
  EXPECT_EQ(willow.leaf.distribution, 3);
  EXPECT_EQ(willow.smooth, 0.0f);  // Smooth and LeafBend are read too
  EXPECT_EQ(willow.leaf.bend, 0.3f);
  EXPECT_FLOAT_EQ(willow.leaves, 10.0f);  // the file's value, not the paper's
}

TEST(SpeciesParams, JsonRoundTripsEveryParameter) {
  WeberPennParams p = bundled_species_params("ca_black_oak");
  p.leaf.down_angle = 33.5f;
  p.leaf.scale_v = 0.25f;
  p.z_scale = 1.1f;
  const WeberPennParams back = species_params_from_json(species_params_to_json(p), "round trip");
  EXPECT_EQ(back, p);
}

TEST_F(SpeciesFile, OutOfRangeValuesNameFileParamAndRange) {
  const auto levels = write("levels.xml", xml_with("<param name='Levels' value='0'/>"));
  EXPECT_EQ(error_of<InvalidParameter>(levels), levels.string() + ": param Levels: value 0 is outside [1, 9]");
  const auto deep = write("deep.xml", xml_with("<param name='Levels' value='10'/>"));
  EXPECT_THAT(error_of<InvalidParameter>(deep), HasSubstr("param Levels: value 10 is outside [1, 9]"));
  const auto scale = write("scale.xml", xml_with("<param name=\"Scale\" value=\"-2\"/>"));
  EXPECT_THAT(error_of<InvalidParameter>(scale), HasSubstr("param Scale: value -2 is outside"));
  const auto res = write("res.xml", xml_with("<param name='2CurveRes' value='0'/>"));
  EXPECT_THAT(error_of<InvalidParameter>(res), HasSubstr("param 2CurveRes: value 0 is outside [1, 200]"));
  const auto shape = write("shape.xml", xml_with("<param name='Shape' value='9'/>"));
  EXPECT_THAT(error_of<InvalidParameter>(shape), HasSubstr("param Shape: value 9 is outside [0, 8]"));
  const auto nan = write("nan.xml", xml_with("<param name='Ratio' value='nan'/>"));
  EXPECT_THAT(error_of<InvalidParameter>(nan), HasSubstr("param Ratio: value nan is outside"));
  const auto fraction = write("fraction.xml", xml_with("<param name='Shape' value='2.5'/>"));
  EXPECT_THAT(error_of<InvalidParameter>(fraction), HasSubstr("param Shape: value 2.5 is not an integer"));
  const auto json = write("bad.json", R"({"name": "x", "params": {"1Taper": 3.5}})");
  EXPECT_THAT(error_of<InvalidParameter>(json), HasSubstr("bad.json: param 1Taper: value 3.5 is outside [0, 3]"));
}

TEST_F(SpeciesFile, MalformedInputsGiveTheirOwnMessages) {
  const auto broken = write("broken.xml", "<arbaro><species name='x'><param name='Shape' value='1'></species>");
  EXPECT_THAT(error_of<FileError>(broken), HasSubstr(broken.string() + ": malformed XML"));
  const auto no_species = write("empty.xml", "<?xml version='1.0'?><arbaro></arbaro>");
  EXPECT_THAT(error_of<FileError>(no_species), HasSubstr("empty.xml: no <species> element"));
  const auto text = write("text.xml", xml_with("<param name='Ratio' value='thin'/>"));
  EXPECT_THAT(error_of<FileError>(text), HasSubstr("text.xml: param Ratio: 'thin' is not a number"));
  const auto no_value = write("novalue.xml", xml_with("<param name='Ratio'/>"));
  EXPECT_THAT(error_of<FileError>(no_value), HasSubstr("param Ratio: missing value attribute"));
  const auto bad_json = write("bad.json", "{\"params\": {\"Shape\": }");
  EXPECT_THAT(error_of<FileError>(bad_json), HasSubstr("bad.json: malformed JSON"));
  const auto typo = write("typo.json", R"({"params": {"Shpae": 1}})");
  EXPECT_THAT(error_of<FileError>(typo), HasSubstr("typo.json: param Shpae: unknown parameter name"));
  const auto string_value = write("string.json", R"({"params": {"Scale": "big"}})");
  EXPECT_THAT(error_of<FileError>(string_value), HasSubstr("param Scale: expected a number"));
  const auto other = write("tree.txt", "Shape=1");
  EXPECT_THAT(error_of<FileError>(other), HasSubstr("tree.txt: unknown species file type"));
  EXPECT_THAT(error_of<FileError>(dir_ / "missing.xml"), HasSubstr("missing.xml"));
}

TEST_F(SpeciesFile, AMisspeltParameterIsRefusedNamingTheClosestValidName) {
  const auto xml = write("typo.xml", xml_with("<param name='LeafStemLength' value='0.5'/>\n"
                                              "<param name='Levels' value='2'/>\n"));
  EXPECT_EQ(error_of<FileError>(xml),
            xml.string() + ": param LeafStemLength: unknown parameter name (did you mean LeafStemLen?)");
  const auto json = write("typo.json", R"({"params": {"1Brances": 3}})");
  EXPECT_EQ(error_of<FileError>(json),
            json.string() + ": param 1Brances: unknown parameter name (did you mean 1Branches?)");
  EXPECT_EQ(closest_species_param_name("attractionup"), "AttractionUp");

  // --lenient: a warning with the same words, the parameter skipped, the rest read.
  std::vector<std::string> warnings;
  SpeciesReadOptions lenient;
  lenient.lenient = true;
  lenient.warn = [&](const std::string& w) { warnings.push_back(w); };
  const WeberPennParams p = load_species_params(xml, lenient);
  EXPECT_EQ(p.levels, 2);
  EXPECT_EQ(p.leaf.stem_length, 0.5f);  // Arbaro's default: the misspelt value was not used
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_THAT(warnings[0],
              HasSubstr("param LeafStemLength: unknown parameter name (did you mean LeafStemLen?); skipped"));
}

TEST(SpeciesParams, CheckRejectsWhatFilesCannotSay) {
  WeberPennParams p;
  EXPECT_NO_THROW(check_species_params(p));
  p.level[3].taper = NAN;
  EXPECT_THROW(check_species_params(p), InvalidParameter);
  p.level[3].taper = 1.0f;
  p.leaf.down_angle = 400.0f;
  try {
    check_species_params(p, "mine");
    FAIL() << "no exception";
  } catch (const InvalidParameter& e) {
    EXPECT_STREQ(e.what(), "mine: param LeafDownAngle: value 400 is outside [-180, 180]");
  }
}

}  // namespace
}  // namespace treekit
