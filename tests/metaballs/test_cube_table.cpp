// The generated marching-cubes case table: the view the triangle pass reads agrees with the
// functions.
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
