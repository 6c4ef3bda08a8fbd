#pragma once
// The simulator's built-in object set: household-like objects generated from a seed, so that
// nudge runs with no assets at all. Each object is written as a folder in exactly the format of
// ../shared/assets/ycb/README.md (object.json, visual.obj, texture.png, collision_NN.stl), so
// every loader of that format also loads these.
//
// Kinds: boxes, cans, balls, bottles (body, shoulder, neck, cap), bowls and mugs with a handle,
// 4–22 cm in size, 0.05–0.8 kg. Bowls and mugs are genuinely concave (an open top and a wall
// with thickness); a mug's handle is a closed tube that overlaps the wall, as a second closed
// shell of the same OBJ. Textures (512×512, stripes, printed labels, mottled noise or plain
// colours) are saturated and varied, for colour segmentation.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace nudge::sim {

/// Writes `count` object folders generated from `seed` into `dir` (created if needed) and
/// returns their ids in order, "p00_box", "p01_mug", ... (index with at least two digits, then
/// the kind). The kinds of each block of six consecutive objects are a seed-drawn permutation of
/// all six kinds; object k depends only on (seed, k), so a smaller count gives a prefix of a
/// larger one. Fully deterministic: the same seed gives byte-identical files.
///
/// Each folder is written into a temporary sibling folder first and renamed into place at the
/// end, so a folder under its final name is always complete; an existing folder of the same id
/// is replaced. Throws nudge::Error when count is not in [1, 1000] or `dir` is not writable.
std::vector<std::string> writeProceduralObjectSet(std::uint64_t seed, int count,
                                                  const std::filesystem::path& dir);

}  // namespace nudge::sim
