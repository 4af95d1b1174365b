// The generated marching-cubes case table: the view the triangle pass reads agrees with the
// functions.
#include <bit>
#include <set>

#include <gtest/gtest.h>

#include "modeling/metaballs/cube_table.h"

namespace ct = sb::modeling::metaballs::cube_table;

// The same cases for every configuration and every subset of its ambiguous faces, the bits of
// the other faces ignored.
TEST(MetaballCubeTable, ViewGivesTheSameCasesAsTheLookup) {
  const ct::View view = ct::view();
  int ambiguous_configs = 0;
  for (int config = 0; config < 256; ++config) {
    ASSERT_EQ(view.ambiguous_faces(config), ct::ambiguous_faces(config)) << config;
    ambiguous_configs += ct::ambiguous_faces(config) != 0 ? 1 : 0;
    for (int joined = 0; joined < 64; ++joined) {
      ASSERT_EQ(&view.lookup(config, joined), &ct::lookup(config, joined))
          << "config " << config << " joined " << joined;
    }
  }
  EXPECT_GT(ambiguous_configs, 0);
}

// A configuration's cases are one per subset of its ambiguous faces: distinct subsets give
// distinct cases, and the joined bits of the other faces change nothing.
TEST(MetaballCubeTable, EachSubsetOfTheAmbiguousFacesHasItsOwnCase) {
  EXPECT_EQ(ct::compress_joined(0b101010, 0b101010), 0b111u);
  EXPECT_EQ(ct::compress_joined(0b100010, 0b101010), 0b101u);
  EXPECT_EQ(ct::compress_joined(0b010101, 0b101010), 0u);
  for (int config = 0; config < 256; ++config) {
    const unsigned amb = ct::ambiguous_faces(config);
    std::set<const ct::Case*> cases;
    for (int joined = 0; joined < 64; ++joined) {
      const auto& c = ct::lookup(config, joined);
      EXPECT_EQ(&c, &ct::lookup(config, joined & static_cast<int>(amb))) << config;
      cases.insert(&c);
    }
    EXPECT_EQ(cases.size(), std::size_t{1} << std::popcount(amb)) << config;
  }
}
