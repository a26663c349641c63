//! Typed errors of the optimiser and the BAL reader.

/// Everything that can go wrong while reading a problem or solving it.
#[derive(Debug, thiserror::Error)]
pub enum OptimError {
    /// A BAL file could not be parsed.
    #[error("{path}: line {line}, {field}: {message}")]
    BalParse {
        /// File that was read.
        path: String,
        /// 1-based line number of the offending token (the last line when the file ended early).
        line: usize,
        /// Which field was expected there (e.g. "camera 3 parameter 7").
        field: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// A file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// File that was accessed.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The problem has no residual blocks.
    #[error("the problem has no observations (residual blocks): add some before solving")]
    NoResiduals,
    /// A block id does not belong to this problem.
    #[error("parameter block {0} does not exist in this problem")]
    UnknownBlock(usize),
    /// A parameter block was given no values.
    #[error("parameter blocks must have at least one value")]
    EmptyBlock,
    /// A point block is larger than the Schur eliminator supports.
    #[error("point block of size {0} is too large: point blocks hold at most {max} values", max = crate::problem::MAX_POINT_SIZE)]
    PointBlockTooLarge(usize),
    /// A parameter value is NaN or infinite.
    #[error("parameter block {block} value {component} is not finite ({value}): fix the initial value")]
    NonFiniteParameter {
        /// Block index.
        block: usize,
        /// Index inside the block.
        component: usize,
        /// Offending value.
        value: f64,
    },
    /// A residual was attached to blocks that do not match its declared shape.
    #[error("residual {residual}: {message}")]
    ResidualShape {
        /// Residual index (order of `add_residual`).
        residual: usize,
        /// What does not match.
        message: String,
    },
    /// A residual evaluates to NaN/inf at the initial parameters.
    #[error("residual {residual} is not finite at the initial parameters: check its observation and the blocks it reads")]
    NonFiniteResidual {
        /// Residual index.
        residual: usize,
    },
    /// A variable point lies behind every camera that observes it.
    #[error(
        "point block {block} is behind every camera observing it: drop the point or fix its initial value"
    )]
    PointBehindAllCameras {
        /// Block index of the point.
        block: usize,
    },
    /// An observation or constructor argument is invalid.
    #[error("invalid observation: {0}")]
    InvalidObservation(String),
    /// A solver option is out of range.
    #[error("invalid solver option {name}: {message}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The normal equations could not be factorised.
    #[error(
        "linear solve failed: {0}; fix the gauge (hold a pose and the scale constant) or add observations"
    )]
    LinearSolve(#[from] crate::linear::LinearSolveError),
}
