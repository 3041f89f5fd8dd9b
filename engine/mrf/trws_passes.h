// engine/mrf/trws_passes.h
// The inner loops of TRW-S (Kolmogorov 2006, Fig. 3; paper Sect. 6.3) over the padded message
// layout: the forward and backward passes and the labelling read off the stored messages, in
// Highway SIMD over the labels (runtime dispatch) with a scalar reference of each.
//
// Cost model, per pass: every node sums the messages of all its incident edges into its belief
// (deg x P adds) and sends one message per edge in the pass direction (a min-convolution of L
// rows of P: L x P adds and mins, with the edge's cost matrix, which windows share between all
// spatial and all temporal edges, so it stays in L1). KITTI windows (K = 5, P = 8, ~125
// neighbours a patch) are bound by these adds: one 8-float vector per message row on AVX2 and
// AVX-512. On AVX-512 with P = 8 a node's messages are sent sixteen at a time with lanes = edges
// (L x L adds and mins of 16-lane vectors, no horizontal minimum; the rows transposed in and out
// by 3 stages of two-source permutes, ~60 shuffle uops a block of 16 with the row inserts and
// extracts, fewer where a block's edges are numbered in a run): the forward sends cost ~0.6x
// the paired rows-of-labels code; the beliefs (4 chains of row adds, ~45% of the forward pass
// now) are unchanged. The vector code performs the scalar code's IEEE operations in the same
// order (no fused multiply-add), so every target gives the reference's messages, bound and
// labels.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/mrf/message_graph.h"
#include "engine/mrf/trws.h"

namespace ul::mrf::internal {

/// Forward pass: nodes in ascending order, each replacing the message of every edge to a
/// higher node by the one it sends (min_xi gamma_i D_i - m + theta). `msg` holds E x P floats,
/// each edge's message pointing to the node that reads it next.
void TrwsForwardPass(const MessageGraph& g, const float* gamma, float* msg);
/// Backward pass (descending, messages to lower nodes); returns `bound` plus the normalisation
/// constants of the node beliefs and of the messages sent, summed in double in node order.
double TrwsBackwardPass(const MessageGraph& g, const float* gamma, float* msg, double bound);
/// ExtractLabels (message_graph.h) with the stored messages as the incoming ones, into `labels`
/// (resized to N).
void ExtractStoredLabels(const MessageGraph& g, bool descending, const float* msg,
                         std::vector<int>* labels);


/// Reused between calls of PolishIcm so that labelling every iteration allocates nothing.
struct IcmScratch {
  std::vector<uint8_t> stale;  ///< per node: a neighbour changed since it was last visited
};
/// ICM sweeps over the padded layout: each node in turn takes the label minimising its unary
/// cost plus the true pairwise costs to its neighbours' current labels (ties keep the current
/// label, else the first minimum). Stops early when a sweep changes nothing. Never raises the
/// energy. A node none of whose neighbours changed since its last visit would keep its label, so
/// only the others are visited: the first sweep visits every node, later ones the few near a
/// change, with PolishIcmRef's result.
void PolishIcm(const MessageGraph& g, int sweeps, std::vector<int>* labels, IcmScratch* scratch);

/// Scalar references of the four (tests, and the vector code's specification); PolishIcmRef
/// visits every node every sweep.
void TrwsForwardPassRef(const MessageGraph& g, const float* gamma, float* msg);
double TrwsBackwardPassRef(const MessageGraph& g, const float* gamma, float* msg, double bound);
void ExtractStoredLabelsRef(const MessageGraph& g, bool descending, const float* msg,
                            std::vector<int>* labels);
void PolishIcmRef(const MessageGraph& g, int sweeps, std::vector<int>* labels);

/// SolveTrws with the scalar references throughout (tests).
Result<SolveResult> SolveTrwsReference(const PairwiseModel& model, const TrwsOptions& options);

}  // namespace ul::mrf::internal
