//! Aligned text tables as the bench prints them and writes them to `table.txt` files.

use tabled::builder::Builder;
use tabled::settings::object::Columns;
use tabled::settings::{Alignment, Padding, Style};

/// How the cells of a column line up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Padded on the right (text).
    Left,
    /// Padded on the left (numbers).
    Right,
}

/// `header` over `rows`, every column padded to its widest cell and aligned as `align` says
/// for its index, columns two spaces apart, no trailing spaces; a row of empty cells is a
/// blank line.
pub fn render<H: AsRef<str>>(
    header: &[H],
    rows: &[Vec<String>],
    align: impl Fn(usize) -> Align,
) -> String {
    let mut builder = Builder::default();
    builder.push_record(header.iter().map(AsRef::as_ref));
    for row in rows {
        builder.push_record(row.iter().map(String::as_str));
    }
    let mut table = builder.build();
    table.with(Style::empty()).with(Padding::new(0, 2, 0, 0));
    for column in 0..header.len() {
        if align(column) == Align::Right {
            table.modify(Columns::one(column), Alignment::right());
        }
    }
    let mut out = String::new();
    for line in table.to_string().lines() {
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// [`render`] with every column right-aligned.
pub fn right_aligned<H: AsRef<str>>(header: &[H], rows: &[Vec<String>]) -> String {
    render(header, rows, |_| Align::Right)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_padded_to_their_widest_cell_two_spaces_apart() {
        let rows = vec![
            vec!["dz".to_owned(), "1.5".to_owned(), "a note".to_owned()],
            vec![String::new(), String::new(), String::new()],
            vec!["dy".to_owned(), "–".to_owned(), String::new()],
        ];
        let text = render(&["scenario", "v", "note"], &rows, |i| {
            if i == 1 {
                Align::Right
            } else {
                Align::Left
            }
        });
        assert_eq!(
            text,
            "scenario    v  note\ndz        1.5  a note\n\ndy          –\n"
        );
        assert_eq!(right_aligned(&["a", "bb"], &[]), "a  bb\n");
    }
}
