//! The tables of names the command line and the configuration use for
//! enums (fault kinds, robustness axes, tuned gains): one lookup each way.

/// The name of `value` in `table` ("?" if it is missing, which a test of
/// each table rules out).
pub fn name_of<T: PartialEq + Copy>(table: &[(&'static str, T)], value: T) -> &'static str {
    table
        .iter()
        .find(|(_, v)| *v == value)
        .map_or("?", |(n, _)| n)
}

/// The value named `name` in `table`.
pub fn find<T: Copy>(table: &[(&'static str, T)], name: &str) -> Option<T> {
    table.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
}

/// Every name of `table`, comma-separated, for a message.
pub fn list<T>(table: &[(&'static str, T)]) -> String {
    table.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_values_map_both_ways() {
        let t = [("one", 1), ("two", 2)];
        assert_eq!((name_of(&t, 2), name_of(&t, 3)), ("two", "?"));
        assert_eq!((find(&t, "one"), find(&t, "three")), (Some(1), None));
        assert_eq!(list(&t), "one, two");
    }
}
