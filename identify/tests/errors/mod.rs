//! An assertion on the identify crate's typed errors, shared by the tests that check what failed.

/// Asserts that `$err` is of kind `$kind` and matches `$pattern`, showing the error if not.
macro_rules! assert_error {
    ($err:expr, $kind:expr, $pattern:pat) => {{
        let err = &$err;
        assert_eq!(err.kind(), $kind, "{err}");
        assert!(matches!(err, $pattern), "{err}");
    }};
}

pub(crate) use assert_error;
