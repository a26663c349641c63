//! Wide-baseline image features for markerless: a SIFT-class detector/descriptor (DoG scale
//! space, RootSIFT), ORB (oriented FAST + rotated BRIEF), brute-force descriptor matching with
//! the mutual and ratio tests, approximate k-d tree search for large descriptor sets, and
//! two-view geometric verification (F / E / H with classification into general, planar and
//! pure-rotation geometry), and image pairs to match: sequential, exhaustive, and loop candidates
//! retrieved by VLAD global vectors over a k-means codebook.
//!
//! Coordinates are input-image pixels with `(0, 0)` at the centre of the top-left pixel, x right,
//! y down. Angles are radians measured from +x towards +y (clockwise on screen).

mod blur;
mod error;
mod fast_math;
mod kdtree;
mod keypoint;
mod matching;
mod orb;
mod pairs;
mod scale_space;
mod sift;
mod spare;
mod verify;
mod vocabulary;

pub use error::FeatureError;
pub use kdtree::{match_approx, KdTree};
pub use keypoint::Keypoint;
pub use matching::{hamming, match_binary, match_float, Match, MatchParams};
pub use orb::{
    learn_orb_pattern, orb, orb_with_pattern, BinaryDescriptor, BinaryTest, LearnedPattern, OrbFeatures,
    OrbParams, PatternLearning, LEARNED_PATCH, LEARNED_PATTERN,
};
pub use pairs::{exhaustive_pairs, loop_candidates, sequential_pairs, Candidate, LoopParams};
pub use sift::{sift, SiftFeatures, SiftParams, SIFT_DIM};
pub use verify::{
    verify_bearings, verify_calibrated, verify_uncalibrated, TwoViewConfig, TwoViewGeometry, VerifyParams,
};
pub use vocabulary::{Codebook, CodebookParams};
