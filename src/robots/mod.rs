//! The robots built into sorofit, each implementing [`crate::robot::Robot`], and the registry
//! that lists them. This list is the only place their names are enumerated: every command,
//! reader and error message goes through [`registry`].

pub mod inchworm;
pub mod rolling;
pub mod snake;

pub use inchworm::InchwormRobot;
pub use rolling::RollingRobot;
pub use snake::SnakeRobot;

use crate::robot::Registry;

/// The built-in robots, in the order `sorofit models` lists them.
pub fn registry() -> Registry {
    Registry::new(vec![&InchwormRobot, &SnakeRobot, &RollingRobot])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_consistent() {
        let r = registry();
        for name in r.names() {
            r.defaults(name).unwrap();
        }
    }

    #[test]
    fn unknown_models_are_named_with_the_known_ones() {
        let e = registry().get("worm").err().unwrap().to_string();
        assert_eq!(e, "unknown model `worm` (known: inchworm, snake, rolling)");
    }

    #[test]
    #[should_panic(expected = "two robots are named `snake`")]
    fn a_name_registered_twice_is_refused() {
        let _ = registry().with(&SnakeRobot);
    }
}
