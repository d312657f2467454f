// JSON from clients: parsing within bounds, and schemas whose costly keywords are bounded.
#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/schema.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "test_data.h"

namespace handlab::api {
namespace {

using nlohmann::json;

// The InputError parse_json throws for `text`.
InputError parse_failure(const std::string& text) {
  try {
    parse_json(text, "request body");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "parsed: " << text.substr(0, 100);
  return InputError("", 0, "", "");
}

std::string nested_arrays(int depth) { return std::string(depth, '[') + std::string(depth, ']'); }

TEST(ParseJson, NestingUpToTheLimitIsAccepted) {
  const json doc = parse_json(nested_arrays(kMaxJsonDepth), "request body");
  const json* inner = &doc;
  int depth = 1;
  while (!inner->empty()) inner = &(*inner)[0], ++depth;
  EXPECT_EQ(depth, kMaxJsonDepth);
}

TEST(ParseJson, ADeeperDocumentIsRefusedWithThePointerOfTheFirstContainerTooDeep) {
  const InputError e = parse_failure(nested_arrays(kMaxJsonDepth + 1));
  std::string pointer;
  for (int i = 0; i < kMaxJsonDepth; ++i) pointer += "/0";
  EXPECT_EQ(e.field(), pointer);
  EXPECT_NE(e.message().find(std::to_string(kMaxJsonDepth)), std::string::npos) << e.message();

  // Keys (escaped as RFC 6901 says) and indices after earlier siblings.
  std::string doc = R"({"a": 1, "p/q~": [0, {"x": )";
  for (int i = 0; i < kMaxJsonDepth; ++i) doc += R"({"k": )";
  EXPECT_EQ(parse_failure(doc).field().substr(0, 15), "/p~1q~0/1/x/k/k");
}

TEST(ParseJson, AHundredThousandLevelsNeverBecomeATree) {
  // Built, destroyed or dumped as a tree, this overflows the stack (issue 13, item 1).
  std::string doc = R"({"type": "pca", "params": )";
  for (int i = 0; i < 100000; ++i) doc += R"({"a": )";
  doc += "1" + std::string(100000, '}') + "}";
  const InputError e = parse_failure(doc);
  EXPECT_EQ(e.field().substr(0, 12), "/params/a/a/");
}

TEST(ParseJson, MoreValuesThanTheBudgetAreRefusedBeforeTheyAreBuilt) {
  // [[], [], ...] takes some 50 bytes of tree per 3 bytes of text (issue 13, item 7).
  std::string doc = "{\"posture_deg\": [";
  for (int i = 0; i < 1000; ++i) doc += "[],";
  doc += "[]]}";
  EXPECT_EQ(parse_json(doc, "x", 1003).at("posture_deg").size(), 1001u);  // 2 + 1001 values
  try {
    parse_json(doc, "x", 1002);
    ADD_FAILURE() << "parsed";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/posture_deg/1000");
    EXPECT_NE(e.message().find("more than 1002 values"), std::string::npos) << e.message();
  }
  EXPECT_GE(kMaxJsonValues, 100000u * (1 + 16 * 5));  // the largest boresight capture fits
}

TEST(ParseJson, ANumberBeyondADoubleIsAParseErrorWithItsPosition) {
  const InputError e = parse_failure("{\n  \"t\": 1e999\n}");
  EXPECT_EQ(e.line(), 2u);
  EXPECT_NE(e.message().find("line 2, column 12"), std::string::npos) << e.message();
  EXPECT_NE(e.message().find("1e999"), std::string::npos) << e.message();
  EXPECT_EQ(parse_failure("[-1e400]").line(), 1u);
  EXPECT_EQ(parse_json("[1e308, -1e-400]", "x")[0], 1e308);  // in range, or underflow to 0
}

TEST(ParseJson, MalformedJsonSaysWhere) {
  const InputError e = parse_failure("{\"code\": \n");
  EXPECT_EQ(e.source(), "request body");
  EXPECT_EQ(e.line(), 2u);
  EXPECT_NE(e.message().find("line 2"), std::string::npos) << e.message();
  EXPECT_EQ(e.message().find("[json.exception"), std::string::npos) << e.message();
}

TEST(ParseJson, AnUnterminatedHugeStringIsNotEchoedWhole) {
  const InputError e = parse_failure("[\"" + std::string(1 << 20, 'x'));
  EXPECT_LT(std::string(e.what()).size(), 2 * InputError::kMaxMessage);
}

TEST(Excerpt, LongValuesAreCutWithTheirLength) {
  EXPECT_EQ(excerpt("abc"), "abc");
  EXPECT_EQ(excerpt(std::string(kMaxShownValue, 'a')), std::string(kMaxShownValue, 'a'));
  const std::string cut = excerpt(std::string(1000, 'a'));
  EXPECT_EQ(cut, std::string(kMaxShownValue, 'a') + "\u2026 (1000 bytes)");
  // A two-byte character across the cut is left out whole.
  const std::string accented = std::string(kMaxShownValue - 1, 'a') + "\u00e9" + "bbb";
  EXPECT_EQ(excerpt(accented), std::string(kMaxShownValue - 1, 'a') + "\u2026 (" +
                                   std::to_string(accented.size()) + " bytes)");
}

TEST(Excerpt, InputErrorsCutTheirFieldMessageAndCauses) {
  const std::string huge(1 << 20, 'x');
  const InputError e("upload.csv", 3, huge, huge, {{huge, huge}});
  EXPECT_LE(e.field().size(), kMaxShownValue + 32);
  EXPECT_LE(e.message().size(), InputError::kMaxMessage + 32);
  EXPECT_LE(e.problems().at(0).pointer.size(), kMaxShownValue + 32);
  EXPECT_LE(e.problems().at(0).message.size(), InputError::kMaxMessage + 32);
  EXPECT_LE(std::string(e.what()).size(), InputError::kMaxMessage + kMaxShownValue + 64);
  EXPECT_NE(e.message().find("(1048576 bytes)"), std::string::npos);
}

// Every schema object under schemas/, with where it is.
void each_schema_object(const json& node, const std::string& where,
                        const std::function<void(const json&, const std::string&)>& visit) {
  if (node.is_object()) visit(node, where);
  if (node.is_object())
    for (const auto& [k, v] : node.items()) each_schema_object(v, where + "/" + k, visit);
  if (node.is_array())
    for (std::size_t i = 0; i < node.size(); ++i)
      each_schema_object(node[i], where + "/" + std::to_string(i), visit);
}

TEST(Schemas, EveryPatternHasAMaxLengthAndEveryUniqueItemsAMaxItems) {
  const auto dir = test::data_path("../../schemas");
  int files = 0, patterns = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    if (!entry.path().string().ends_with(".schema.json")) continue;
    ++files;
    const json schema = json::parse(test::read_file(entry.path()));
    each_schema_object(schema, entry.path().filename().string(),
                       [&](const json& node, const std::string& where) {
                         if (node.contains("pattern") && node.at("pattern").is_string()) {
                           ++patterns;
                           EXPECT_TRUE(node.contains("maxLength")) << where << ": pattern";
                         }
                         if (node.contains("uniqueItems") && !node.at("uniqueItems").is_object()) {
                           EXPECT_TRUE(node.contains("maxItems")) << where << ": uniqueItems";
                         }
                       });
  }
  EXPECT_GE(files, 20);
  EXPECT_GE(patterns, 8);
  for (const auto name : schema_names())  // each compiles, its costly keywords guarded
    EXPECT_NO_THROW(validate(name, json::object())) << name;
}

// The examples the OpenAPI document shows (issue 16 item 1) are documents their schema accepts.
TEST(Schemas, EveryExampleIsValidAgainstItsOwnSchema) {
  int examples = 0;
  for (const auto name : schema_names()) {
    const json schema = json::parse(*schema_text(name));
    const auto check = [&](const json& node, const std::string& target) {
      if (!node.contains("examples")) return;
      for (const json& example : node.at("examples")) {
        ++examples;
        const auto violations = validate(target, example);
        EXPECT_TRUE(violations.empty())
            << target << ": " << example << ": " << violations.front().pointer << " "
            << violations.front().message;
      }
    };
    check(schema, std::string(name));
    if (schema.contains("definitions"))
      for (const auto& [definition, node] : schema.at("definitions").items())
        check(node, std::string(name) + "#/definitions/" + definition);
  }
  EXPECT_GE(examples, 11);
}

TEST(Schemas, AHundredKilobyteDeviceIsAViolationNotACrash) {
  // std::regex overflowed its stack on this pattern against 100 kB (issue 13, item 17).
  const json tracker{{"kind", "liberty"}, {"device", "/dev/" + std::string(100000, 'a')}};
  const auto violations = validate("tracker.schema.json", tracker);
  ASSERT_FALSE(violations.empty());
  bool length = false;
  for (const auto& v : violations)
    if (v.pointer == "/device") length = v.message.find("255") != std::string::npos;
  EXPECT_TRUE(length);
  // Within the length, the pattern still applies.
  const auto dotted = validate("tracker.schema.json", {{"kind", "liberty"}, {"device", "/x/y"}});
  ASSERT_FALSE(dotted.empty());
  EXPECT_EQ(dotted.front().pointer, "/device");
  EXPECT_NE(dotted.front().message.find("regex"), std::string::npos) << dotted.front().message;
  EXPECT_TRUE(
      validate("tracker.schema.json", {{"kind", "liberty"}, {"device", "/dev/ttyUSB0"}}).empty());
}

TEST(Schemas, ASessionNamesATrackerARouteCanName) {
  for (const char* name : {"liberty-lab1", "desk_2.b", ""})
    EXPECT_TRUE(validate("session.schema.json", {{"participant_id", 1}, {"tracker", name}}).empty())
        << name;
  for (const std::string& name :
       std::vector<std::string>{"a/b", "x y", std::string(65, 'a'), std::string(100000, 'a')}) {
    const auto v = validate("session-update.schema.json", {{"tracker", name}});
    ASSERT_FALSE(v.empty()) << name.substr(0, 70);
    EXPECT_EQ(v.front().pointer, "/tracker");
  }
}

TEST(Schemas, ALongArrayIsRefusedByItsLengthBeforeItsItemsAreCompared) {
  // Uniqueness compares every pair and reports each duplicate pair: not on an array too long.
  const json request{{"type", "pca"}, {"sessions", std::vector<int>(201, 7)}};
  const auto violations = validate("job-request.schema.json", request);
  ASSERT_FALSE(violations.empty());
  EXPECT_EQ(violations.front().pointer, "/sessions");
  EXPECT_NE(violations.front().message.find("200"), std::string::npos);
  for (const auto& v : violations)
    EXPECT_EQ(v.message.find("uniqueness"), std::string::npos) << v.message;
  EXPECT_EQ(
      validate("job-request.schema.json", {{"type", "pca"}, {"sessions", {7, 7}}}).front().pointer,
      "/sessions");  // within the length, duplicates still count
}

TEST(Schemas, ManyBadItemsAreReportedAsTheFirstHundred) {
  const json request{{"type", "pca"}, {"participants", std::vector<int>(900, 1)}};
  try {
    validate_or_throw("job-request.schema.json", request, "request body");
    FAIL() << "valid";
  } catch (const InputError& e) {
    EXPECT_LE(e.problems().size(), 100u);
    EXPECT_NE(e.message().find("more"), std::string::npos);
  }
}

// Issue 19: a job's defaults are its schema's, one source: every job type's defaults (with its
// required parameters given) are valid parameters of that type, a given value wins, and the
// defaults are the documents' own (read here from the schema files of the source tree).
TEST(JobSchemas, EveryJobsDefaultsAreItsSchemasAndValid) {
  for (const std::string& type : job_types()) {
    const nlohmann::json schema = nlohmann::json::parse(
        std::ifstream(test::data_path("../../schemas/jobs/" + type + ".schema.json")));
    nlohmann::json required = nlohmann::json::object();
    if (type == "validation")
      required["fixtures"] =
          nlohmann::json::parse(R"([{"movement": "J1", "set_deg": {"I_MCP_flexion": 30}}])");
    const nlohmann::json params = job_params(type, required);
    for (const auto& [key, property] : schema.at("properties").items())
      if (property.contains("default")) {
        EXPECT_EQ(params.at(key), property.at("default")) << type;
      }
    EXPECT_NO_THROW(validate_job_params(type, params)) << type << ": " << params.dump();
  }
  EXPECT_EQ(job_params("pca", {{"max_k", 9}}).at("max_k"), 9);
  EXPECT_EQ(job_params("pca", {}).at("max_k"), 6);  // SPEC §5: k = 1..6
  EXPECT_THROW(job_params("no-such-job", {}), NotFound);
}

}  // namespace
}  // namespace handlab::api
