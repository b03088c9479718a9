//! The robots crate's errors.

/// Errors of the robots crate. Each carries the file and element it is about.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read (missing, not a regular file, too large, not UTF-8).
    #[error("{file}: {message}")]
    File {
        /// File path.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The file is not well-formed XML.
    #[error("{file}:{line}:{column}: malformed XML: {message}")]
    Xml {
        /// File path.
        file: String,
        /// Line (1-based).
        line: u32,
        /// Column (1-based).
        column: u32,
        /// Parser message.
        message: String,
    },
    /// An element has a missing or invalid value.
    #[error("{file}:{line}: {element}: {problem}")]
    Invalid {
        /// File path.
        file: String,
        /// Line of the element (1-based).
        line: u32,
        /// The element, e.g. `joint 'right_j1' <origin>`.
        element: String,
        /// What is wrong.
        problem: String,
    },
    /// A joint names a link that is not defined.
    #[error("{file}: joint '{joint}' names {role} link '{link}', which is not defined")]
    MissingLink {
        /// File path.
        file: String,
        /// Joint name.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link name.
        link: String,
    },
    /// The joints form a loop.
    #[error("{file}: joint '{joint}' closes a kinematic loop (links must form a tree)")]
    Loop {
        /// File path.
        file: String,
        /// A joint on the loop.
        joint: String,
    },
    /// There is not exactly one root link.
    #[error("{file}: the links must form one tree with one root, found roots {roots:?}")]
    Roots {
        /// File path.
        file: String,
        /// Links without a parent joint.
        roots: Vec<String>,
    },
    /// A joint's lower limit is above its upper limit.
    #[error("{file}: joint '{joint}': lower limit {lower} > upper limit {upper}")]
    LimitOrder {
        /// File path.
        file: String,
        /// Joint name.
        joint: String,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A joint value lies outside its limits.
    #[error("joint '{joint}' = {value} is outside its limits [{min}, {max}]")]
    JointOutOfLimits {
        /// Joint name.
        joint: String,
        /// The value.
        value: f64,
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
    },
    /// A configuration has the wrong number of values.
    #[error("robot '{robot}' has {expected} joints, got {got} values")]
    WrongDof {
        /// Robot name.
        robot: String,
        /// Degrees of freedom.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint '{joint}' value {value} is not finite")]
    NonFinite {
        /// Joint name.
        joint: String,
        /// The value.
        value: f64,
    },
    /// No built-in robot of that name.
    #[error("unknown robot '{name}'; built-in robots: {known}")]
    UnknownRobot {
        /// Requested name.
        name: String,
        /// The known names.
        known: String,
    },
    /// No link of that name.
    #[error("robot '{robot}' has no link named '{link}'")]
    UnknownLink {
        /// Robot name.
        robot: String,
        /// Requested link.
        link: String,
    },
    /// A parameter is out of range.
    #[error("{what} = {value} is out of range {range}")]
    OutOfRange {
        /// The parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range.
        range: &'static str,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
