//! The binaries the end-to-end tests run are built from the tree as it is: `cargo test -p
//! stewart-hil-tests` does not rebuild `platform-ctl` or `plant-emulator` beside the tests,
//! so after a change to their sources the ones there are old and must not be the ones run.

use plant_emulator::process::newer_source;
use stewart_hil_tests::{binary, EMULATOR, PLATFORM_CTL, ROBOCLAW};

#[test]
fn the_binaries_under_test_are_newer_than_every_source_they_were_built_from() {
    for name in [EMULATOR, PLATFORM_CTL, ROBOCLAW] {
        let bin = binary(name).expect("the binary is found or built");
        assert_eq!(
            newer_source(&bin).expect("its dep-info reads"),
            None,
            "{} is older than a source it was built from",
            bin.display()
        );
    }
}
