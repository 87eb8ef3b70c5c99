//! The pages and the wire kept together: every message of
//! `docs/robot-interface.md` and `docs/mission-interface.md` has an example
//! on its page, every example is valid against the schema generated from
//! the message's type (no field the type lacks, no null), and every field
//! of every type appears in an example.

use mission_e2e::schemas::check_page;

#[test]
fn the_robot_interface_page_shows_every_message_and_field_as_the_types_define_them() {
    let p = check_page("docs/robot-interface.md", &robot_interface::schemas());
    assert!(
        p.is_empty(),
        "docs/robot-interface.md disagrees with the types:\n{}",
        p.join("\n")
    );
}

#[test]
fn the_mission_interface_page_shows_every_message_and_field_as_the_types_define_them() {
    let p = check_page("docs/mission-interface.md", &mission_runtime::net::remote::schemas());
    assert!(
        p.is_empty(),
        "docs/mission-interface.md disagrees with the types:\n{}",
        p.join("\n")
    );
}
