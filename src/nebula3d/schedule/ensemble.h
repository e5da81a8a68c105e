// What one photograph leaves open (issue #26): `reconstruct --ensemble K`
// runs K reconstructions that differ in the choices the photograph does not
// fix, and returns their mean and the per-voxel standard deviation of the
// luminance. A voxel whose value the Earth view and the symmetry pin down
// comes out the same in every member; one that the run had to infer (the
// asymmetric rest, laid along lines of sight; an off-axis clump) moves.
//
// Member 0 is the run as asked (so K = 1 is that run, with std 0). Members
// 1…K−1 keep its grid and framing (its input box and N, passed as --crop and
// --size, so the volumes are voxel for voxel comparable) and vary, with a
// deterministic generator seeded by --seed:
//  - the camera seed (other virtual camera directions and jitter draws);
//  - the jitter: axial 4° (or --jitter) × U[0.5, 1.5); spherical centre
//    shifts of U[0, 1) voxel (or --jitter × U[0.5, 1.5));
//  - axial: the axis angle, member 0's (estimated or given) + N(0, 2°), a
//    typical error of the automatic axis on the gallery (docs/validation.md);
//  - τ "auto": its scale × exp(N(0, 0.25));
//  - the depth prior of the Earth-view constraint's correction: weights
//    × exp(t·z/R), t ~ N(0, 1.5) (EqualityConstraint::depth_tilt), so that
//    the photograph's asymmetric rest, whose place along its line of sight
//    is unknown, lies nearer or farther from member to member;
//  - how that rest is placed along its ray: gathered onto the symmetric
//    model's bright voxels (weight x²/x̄ + ε, a photograph's default) or
//    spread along the chord (x + ε), with even odds ("placement"; on the
//    shell phantoms the std's correlation with the actual error rose from
//    0.49–0.54 to 0.54–0.60 with the clumps (K = 16, five seeds), docs/validation.md).
// The centre moves only with the framing's whole-pixel box (the box's centre
// is the symmetry centre): up to half a pixel from member 0's estimate.
//
// Test: cli_test Cli.EnsembleWritesMeanAndStd (K = 1: the run, std 0; K = 4:
// the mean of the members, std ≥ 0 and high off the symmetry),
// docs/validation.md (std against the actual error on phantoms).
#pragma once
#include <string>

#include "nebula3d/io/volume_io.h"  // ensemble_std_path
#include "nebula3d/schedule/reconstruction.h"

namespace neb {

struct EnsembleOutput {
  ReconstructionOutput mean;  // the members' mean; keys: member 0's and nebula3d_ensemble(_varied)
  BrickResult std;            // one channel: the luminance's standard deviation (0 for K = 1)
  std::string varied;         // what was varied, comma-separated
};

// The options of member i (0: o itself) given member 0's result.
ReconstructionOptions ensemble_member(const ReconstructionOptions& o, int i, const BrickResult& first);

// K = o.ensemble members, one after another (as fast as K runs; each frees
// its operators before the next).
EnsembleOutput reconstruct_ensemble(const ReconstructionOptions& o, const Comm& comm = Comm::world(),
                                    const PhotoInMemory& photo = {});

}  // namespace neb
