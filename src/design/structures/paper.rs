//! The seed paper's Tables 1 and 2: the numbering the project keeps for n = 2 and 3.
//! Rows are written as in the paper, `#` non-zero, `0` zero, rows separated by `/`.

use super::LineSpan;

const TABLE_1: &[(&str, &str)] = &[
    ("g^3-1", "###/###"),
    ("g^3-2", "###/##0"),
    ("g^2s-1", "##0/###"),
    ("g^2s-2", "##0/#0#"),
];

const TABLE_2: &[(&str, &str)] = &[
    ("g^4-1", "####/####/####"),
    ("g^4-2", "####/####/###0"),
    ("g^4-3", "####/###0/###0"),
    ("g^4-4", "####/####/##00"),
    ("g^4-5", "####/###0/##00"),
    ("g^3s-1", "###0/####/####"),
    ("g^3s-2", "###0/####/###0"),
    ("g^3s-3", "###0/####/##0#"),
    ("g^3s-4", "###0/####/##00"),
    ("g^3s-5", "###0/####/#00#"),
    ("g^3s-6", "###0/##0#/##0#"),
    ("g^3s-7", "###0/##0#/##00"),
    ("g^3s-8", "###0/##0#/#00#"),
    ("g^3e-1", "###0/###0/####"),
    ("g^3e-2", "###0/###0/##0#"),
    ("g^3e-3", "###0/##00/##0#"),
    ("g^3e-4", "###0/###0/#00#"),
    ("g^3e-5", "###0/##00/#00#"),
    ("g^2s^2-1", "##00/####/####"),
    ("g^2s^2-2", "##00/####/###0"),
    ("g^2s^2-3", "##00/####/#0##"),
    ("g^2s^2-4", "##00/####/#0#0"),
    ("g^2s^2-5", "##00/####/00##"),
    ("g^2s^2-6", "##00/#0##/#0##"),
    ("g^2s^2-7", "##00/#0##/#0#0"),
    ("g^2s^2-8", "##00/#0##/00##"),
    ("g^2se-1", "##00/###0/####"),
    ("g^2se-2", "##00/###0/##0#"),
    ("g^2se-3", "##00/###0/#0##"),
    ("g^2se-4", "##00/#0#0/#0##"),
    ("g^2se-5", "##00/###0/#00#"),
    ("g^2se-6", "##00/###0/00##"),
    ("g^2se-7", "##00/#0#0/00##"),
    ("g^2se-8", "##00/#0#0/#00#"),
];

/// The printed table for `dof` joints (empty for other n).
pub fn table(dof: usize) -> &'static [(&'static str, &'static str)] {
    match dof {
        2 => TABLE_1,
        3 => TABLE_2,
        _ => &[],
    }
}

/// Canonical spans of a printed pattern (columns need not be consecutive runs in a
/// malformed text; such a text yields `None`).
pub fn spans_of(rows_text: &str) -> Option<Vec<LineSpan>> {
    let rows: Vec<&[u8]> = rows_text.split('/').map(str::as_bytes).collect();
    let cols = rows.first()?.len();
    let mut spans = Vec::with_capacity(cols);
    for k in 0..cols {
        let nz: Vec<usize> = (0..rows.len())
            .filter(|&j| rows[j].get(k) == Some(&b'#'))
            .collect();
        let (&first, &last) = (nz.first()?, nz.last()?);
        if last - first + 1 != nz.len() {
            return None;
        }
        spans.push(LineSpan { first, last });
    }
    spans.sort_by(|a, b| a.first.cmp(&b.first).then(b.last.cmp(&a.last)));
    Some(spans)
}

/// Sort key placing the paper's patterns in the paper's order: `(0, position)` for a
/// printed pattern, `(1, 0)` for any other (then ordered by the generic rule).
pub fn rank(dof: usize, lines: &[LineSpan]) -> (usize, usize) {
    table(dof)
        .iter()
        .position(|(_, text)| spans_of(text).as_deref() == Some(lines))
        .map_or((1, 0), |i| (0, i))
}

/// Table 3 as printed (2-dof): per series, the pattern numbers listed under "M_p(i,j) != 0"
/// and "M_p(1,2) = 0".
pub const TABLE_3_PRINTED: &[(&str, &[&[usize]])] =
    &[("g^3", &[&[1, 2], &[1, 2]]), ("g^2s", &[&[1, 2], &[1]])];

const G4_ALL: &[usize] = &[1, 2, 3, 4, 5];

/// Table 4 as printed in the seed text (3-dof): per series, the pattern numbers listed in
/// the columns: non-zero M_p; zero (1,2); (1,3); (2,3); (1,2)(1,3); (1,2)(2,3);
/// (1,3)(2,3); all three.
pub const TABLE_4_PRINTED: &[(&str, &[&[usize]])] = &[
    ("g^4", &[G4_ALL; 8]),
    (
        "g^3s",
        &[
            &[1, 2, 3, 4, 5, 6, 7, 8],
            &[1, 2, 3, 4, 5, 6, 7, 8],
            &[1, 2, 3, 4, 6, 7],
            &[1, 2, 3, 4, 5, 6, 7, 8],
            &[1, 2, 3, 4, 6, 7],
            &[1, 2, 3, 4, 5, 6, 7, 8],
            &[1, 2, 3, 4, 6, 7],
            &[1, 2, 3, 4, 6, 7],
        ],
    ),
    (
        "g^3e",
        &[
            &[1, 2, 3, 4, 5],
            &[1, 2, 3, 4, 5],
            &[1, 2, 3],
            &[1, 2, 3, 4, 5],
            &[1, 2, 3],
            &[1, 2, 3, 4, 5],
            &[1, 2, 3],
            &[1, 2, 3],
        ],
    ),
    (
        "g^2s^2",
        &[
            &[1, 2, 3, 4, 5, 6, 7],
            &[1, 2, 3, 4],
            &[1, 2, 5, 8],
            &[1, 2, 3, 4, 5, 6, 7],
            &[1, 2, 5],
            &[1, 2, 3, 4],
            &[1, 2, 5, 8],
            &[1, 2, 5],
        ],
    ),
    (
        "g^2se",
        &[
            &[1, 2, 3, 4, 5],
            &[1, 2, 3, 5],
            &[1, 2, 6, 7],
            &[1, 2, 3, 4],
            &[1, 2, 6],
            &[1, 2, 3],
            &[1, 2],
            &[1, 2],
        ],
    ),
];
