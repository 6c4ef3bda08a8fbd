#pragma once
// A plain triangle-mesh value type and its file formats: Wavefront OBJ (ASCII), binary STL and
// binary little-endian PLY. The mesh is a struct of arrays of fixed-size Eigen vectors
// (STYLE.md §9); optional per-vertex attributes are either empty or one entry per vertex.
//
// Readers throw nudge::Error naming the file (and, for OBJ, the line) on any broken input:
// missing, truncated, garbage, non-finite numbers, out-of-range indices. Writers validate the
// mesh first and write through nudge::writeAtomically, so a failed write never leaves a
// half-written file under the final name.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <vector>

#include "nudge/core/check.hpp"  // nudge::Error, which the readers and writers throw

namespace nudge {

/// A triangle mesh with optional per-vertex attributes, in whatever unit the caller uses
/// (nudge uses metres).
struct TriangleMesh {
  /// Vertex positions.
  std::vector<Eigen::Vector3d> vertices;
  /// Triangles as vertex indices, counter-clockwise seen from outside (outward normals).
  std::vector<Eigen::Vector3i> faces;
  /// Optional: one texture coordinate per vertex, OBJ convention (v = 0 at the image bottom).
  std::vector<Eigen::Vector2d> uvs;
  /// Optional: one (unit) normal per vertex.
  std::vector<Eigen::Vector3d> normals;
  /// Optional: one RGB colour per vertex.
  std::vector<Eigen::Matrix<unsigned char, 3, 1>> colors;
};

/// Reads the positions and faces of a Wavefront OBJ file. Accepts the face forms v, v/vt,
/// v/vt/vn and v//vn, positive and negative (relative) indices, and triangulates polygons as
/// fans around their first corner; texture coordinates, normals and every other statement
/// (o, g, s, usemtl, mtllib, ...) are ignored. Throws nudge::Error "<file>:<line>: <reason>" on
/// a malformed line, a non-finite number, an index that refers to no earlier element, binary
/// content, or a file without faces.
TriangleMesh readObj(const std::filesystem::path& file);

/// Writes an ASCII OBJ: a comment header, `v` lines, `vt` and `vn` lines when the mesh has uvs
/// or normals, and one `f a/b/c` line per face (the same index for position, texture
/// coordinate and normal, since attributes are per vertex). Numbers are written in their
/// shortest form that reads back to the identical double. Throws nudge::Error on an invalid
/// mesh or a write failure.
void writeObj(const std::filesystem::path& file, const TriangleMesh& mesh);

/// Reads a binary STL file (80-byte header, uint32 count n, n 50-byte records). The file size
/// must be exactly 84 + 50 n. Identical vertices (bit-identical float triples) are merged, so a
/// closed STL surface becomes an indexed closed mesh; facet normals and attribute bytes are
/// ignored. Throws nudge::Error on a missing, truncated, ASCII or empty file or on non-finite
/// coordinates.
TriangleMesh readBinaryStl(const std::filesystem::path& file);

/// Writes a binary STL with each record's facet normal computed from its (float-rounded)
/// corners; a degenerate triangle gets the zero normal. Coordinates are stored as float.
void writeBinaryStl(const std::filesystem::path& file, const TriangleMesh& mesh);

/// Writes a binary little-endian PLY (float x y z, then float nx ny nz when the mesh has
/// normals, then uchar red green blue when it has colours; faces as `list uchar int
/// vertex_indices`), the layout MeshLab, Open3D and CloudCompare read. Texture coordinates are
/// not written.
void writePly(const std::filesystem::path& file, const TriangleMesh& mesh);

/// Signed volume enclosed by the faces (divergence theorem). Positive for a closed mesh wound
/// counter-clockwise seen from outside; meaningful only for closed meshes. Throws nudge::Error
/// on an out-of-range face index.
double signedVolume(const TriangleMesh& mesh);

/// True when the mesh has at least one face and every undirected edge is shared by exactly two
/// faces (a closed 2-manifold edge structure; orientation is not checked). Throws nudge::Error
/// on an out-of-range face index.
bool isClosed(const TriangleMesh& mesh);

/// The mesh with X_BA applied: vertices p_B = X_BA p_A, normals rotated; faces, uvs and colours
/// unchanged.
TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Isometry3d& X_BA);

}  // namespace nudge
