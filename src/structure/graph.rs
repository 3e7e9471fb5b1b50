//! Bipartite matching and strongly connected components, iterative so that deep networks cannot
//! overflow the stack, and linear in the edges for the sparse graphs networks make.

/// A graph's adjacency lists, one per node. Nodes are numbered in 32 bits: at 10^5 masses the
/// matchings' and orderings' arrays of 8- and 16-byte entries outgrew the cache (a greedy
/// matching over 2*10^5 rows took 18 ms against 35 us for 2*10^3); at 4 bytes they fit.
pub trait Adjacency {
    fn nodes(&self) -> usize;
    fn of(&self, node: usize) -> &[u32];
}

impl Adjacency for [Vec<u32>] {
    fn nodes(&self) -> usize {
        self.len()
    }
    fn of(&self, node: usize) -> &[u32] {
        &self[node]
    }
}

impl Adjacency for Vec<Vec<u32>> {
    fn nodes(&self) -> usize {
        self.len()
    }
    fn of(&self, node: usize) -> &[u32] {
        &self[node]
    }
}

/// No node: an unmatched row or column, in the arrays the matchings return.
pub const NONE: u32 = u32::MAX;

/// Whether `x` names a node (is not [`NONE`]), as an index.
pub fn some(x: u32) -> Option<usize> {
    (x != NONE).then_some(x as usize)
}

/// Adjacency lists in one array (compressed rows): a large network's hundreds of thousands of
/// short lists without as many allocations.
#[derive(Clone, Debug)]
pub struct Compressed {
    start: Vec<u32>,
    targets: Vec<u32>,
}

impl Default for Compressed {
    fn default() -> Compressed {
        Compressed::with_capacity(0, 0)
    }
}

impl Compressed {
    pub fn with_capacity(nodes: usize, edges: usize) -> Compressed {
        let mut start = Vec::with_capacity(nodes + 1);
        start.push(0);
        Compressed {
            start,
            targets: Vec::with_capacity(edges),
        }
    }

    /// Appends the next node's list. The structure stage refuses models whose variables or
    /// equations do not fit in 32 bits before it builds any list.
    pub fn push(&mut self, targets: impl IntoIterator<Item = usize>) {
        self.targets.extend(targets.into_iter().map(|t| t as u32));
        self.start.push(self.targets.len() as u32);
    }

    /// Appends the next node's list, written by `fill`, sorted and without repeats.
    pub fn push_sorted_with(&mut self, fill: impl FnOnce(&mut Vec<u32>)) {
        fill(&mut self.targets);
        self.start.push(self.targets.len() as u32);
        self.sort_last();
    }

    /// Sorts the last node's list and removes repeats.
    pub fn sort_last(&mut self) {
        let from = self.start[self.start.len() - 2] as usize;
        self.targets[from..].sort_unstable();
        let mut kept = from;
        for i in from..self.targets.len() {
            if i == from || self.targets[i] != self.targets[kept - 1] {
                self.targets[kept] = self.targets[i];
                kept += 1;
            }
        }
        self.targets.truncate(kept);
        *self.start.last_mut().expect("pushed") = kept as u32;
    }

    /// The total length of the lists.
    pub fn edges(&self) -> usize {
        self.targets.len()
    }
}

impl Adjacency for Compressed {
    fn nodes(&self) -> usize {
        self.start.len() - 1
    }
    fn of(&self, node: usize) -> &[u32] {
        &self.targets[self.start[node] as usize..self.start[node + 1] as usize]
    }
}

/// A maximum matching of rows to columns: `rows.of(r)` lists the columns row r may take.
/// Returns `row_of_col` and `col_of_row`, [`NONE`] where unmatched.
///
/// A greedy assignment, then Hopcroft and Karp's phases: a breadth-first layering from the
/// unmatched rows up to the first free column, then vertex-disjoint augmenting paths along the
/// layers (depth first, explicit stack). O(E sqrt(V)): one depth-first search per unmatched row
/// was O(V E) where the greedy pass leaves long alternating paths (a ladder of 10^4 ideal
/// transformers: 1.1 s, quadratic).
pub fn max_matching<A: Adjacency + ?Sized>(rows: &A, ncols: usize) -> (Vec<u32>, Vec<u32>) {
    const FAR: u32 = u32::MAX;
    let nrows = rows.nodes();
    let mut row_of_col = vec![NONE; ncols];
    let mut col_of_row = vec![NONE; nrows];
    // Cheap assignment first: most rows of a network match greedily.
    for (r, col) in col_of_row.iter_mut().enumerate() {
        if let Some(&c) = rows.of(r).iter().find(|&&c| row_of_col[c as usize] == NONE) {
            row_of_col[c as usize] = r as u32;
            *col = c;
        }
    }
    let mut layer = vec![FAR; nrows];
    let mut queue: Vec<u32> = Vec::new();
    let mut position = vec![0usize; nrows];
    let mut stack: Vec<usize> = Vec::new();
    let mut via: Vec<u32> = Vec::new();
    loop {
        // Layers: free rows at 0, then the rows matched to their columns, and so on, up to the
        // first layer that reaches a free column.
        layer.fill(FAR);
        queue.clear();
        for r in 0..nrows {
            if col_of_row[r] == NONE {
                layer[r] = 0;
                queue.push(r as u32);
            }
        }
        let mut reach = FAR;
        let mut head = 0;
        while head < queue.len() {
            let r = queue[head] as usize;
            head += 1;
            if layer[r] >= reach {
                continue;
            }
            for &c in rows.of(r) {
                match some(row_of_col[c as usize]) {
                    None => reach = reach.min(layer[r] + 1),
                    Some(r2) if layer[r2] == FAR => {
                        layer[r2] = layer[r] + 1;
                        queue.push(r2 as u32);
                    }
                    Some(_) => {}
                }
            }
        }
        if reach == FAR {
            break;
        }
        // Disjoint augmenting paths along the layers; a row that leads nowhere is closed.
        position.fill(0);
        let mut augmented = false;
        for root in 0..nrows {
            if col_of_row[root] != NONE || layer[root] != 0 {
                continue;
            }
            stack.clear();
            via.clear();
            stack.push(root);
            while let Some(&r) = stack.last() {
                let cols = rows.of(r);
                let mut step = None;
                while position[r] < cols.len() {
                    let c = cols[position[r]];
                    position[r] += 1;
                    match some(row_of_col[c as usize]) {
                        None if layer[r] + 1 == reach => {
                            step = Some((c, None));
                            break;
                        }
                        Some(r2) if layer[r2] == layer[r] + 1 => {
                            step = Some((c, Some(r2)));
                            break;
                        }
                        _ => {}
                    }
                }
                match step {
                    Some((c, None)) => {
                        // Flip the path: each row on the stack takes the column after it.
                        via.push(c);
                        for (l, &c) in via.iter().enumerate() {
                            let row = stack[l];
                            row_of_col[c as usize] = row as u32;
                            col_of_row[row] = c;
                        }
                        for &row in &stack {
                            layer[row] = FAR;
                        }
                        augmented = true;
                        break;
                    }
                    Some((c, Some(r2))) => {
                        via.push(c);
                        stack.push(r2);
                    }
                    None => {
                        layer[r] = FAR;
                        stack.pop();
                        via.pop();
                    }
                }
            }
        }
        if !augmented {
            break;
        }
    }
    (row_of_col, col_of_row)
}

/// Looks for an augmenting path from the unmatched row `root` (depth-first, explicit stack).
/// `visited[c] == stamp` marks columns seen in this search.
pub fn augment<A: Adjacency + ?Sized>(
    root: usize,
    rows: &A,
    row_of_col: &mut [u32],
    col_of_row: &mut [u32],
    visited: &mut [u32],
    stamp: u32,
) -> bool {
    // Each frame: (row, next position in its column list); `via[l]` is the column that led from
    // frame l to frame l+1.
    let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
    let mut via: Vec<u32> = Vec::new();
    while let Some(&mut (r, ref mut pos)) = stack.last_mut() {
        if *pos == 0 {
            if let Some(&c) = rows.of(r).iter().find(|&&c| row_of_col[c as usize] == NONE) {
                row_of_col[c as usize] = r as u32;
                col_of_row[r] = c;
                for (l, &c) in via.iter().enumerate().rev() {
                    let row = stack[l].0;
                    row_of_col[c as usize] = row as u32;
                    col_of_row[row] = c;
                }
                return true;
            }
        }
        let cols = rows.of(r);
        let mut next = None;
        while *pos < cols.len() {
            let c = cols[*pos];
            *pos += 1;
            if visited[c as usize] != stamp {
                visited[c as usize] = stamp;
                next = Some(c);
                break;
            }
        }
        match next {
            Some(c) => {
                if let Some(r2) = some(row_of_col[c as usize]) {
                    via.push(c);
                    stack.push((r2, 0));
                }
            }
            None => {
                stack.pop();
                via.pop();
            }
        }
    }
    false
}

/// Tarjan's strongly connected components of `succ`, each emitted after every component it
/// reaches: for "row r needs the value computed by row s" edges, that is solving order. Each
/// component's nodes are sorted.
pub fn tarjan<A: Adjacency + ?Sized>(succ: &A) -> Compressed {
    let n = succ.nodes();
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut on_stack = vec![false; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut out = Compressed::with_capacity(n, n);
    let mut comp = Vec::new();
    let mut next_index = 0u32;
    for start in 0..n {
        if index[start] != NONE {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(start, 0)];
        index[start] = next_index;
        low[start] = next_index;
        next_index += 1;
        stack.push(start as u32);
        on_stack[start] = true;
        while let Some(&mut (v, ref mut pos)) = call.last_mut() {
            if *pos < succ.of(v).len() {
                let w = succ.of(v)[*pos] as usize;
                *pos += 1;
                if index[w] == NONE {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w as u32);
                    on_stack[w] = true;
                    call.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(parent, _)) = call.last() {
                    low[parent] = low[parent].min(low[v]);
                }
                if low[v] == index[v] {
                    comp.clear();
                    while let Some(w) = stack.pop() {
                        on_stack[w as usize] = false;
                        comp.push(w as usize);
                        if w as usize == v {
                            break;
                        }
                    }
                    out.push(comp.iter().copied());
                    out.sort_last();
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_finds_augmenting_paths() {
        // Greedy takes col 0 for row 0; row 1 can only use col 0.
        let rows: Vec<Vec<u32>> = vec![vec![0, 1], vec![0]];
        let (_, col_of_row) = max_matching(&rows, 2);
        assert_eq!(col_of_row, vec![1, 0]);
        // Deficient: two rows, one column.
        let (_, c) = max_matching(&vec![vec![0u32], vec![0]], 1);
        assert_eq!(c.iter().filter(|&&x| x != NONE).count(), 1);
    }

    /// Hopcroft-Karp finds matchings as large as one augmenting search per row (the method it
    /// replaced), and valid ones, on random bipartite graphs of every density.
    #[test]
    fn matchings_are_maximum_and_valid_on_random_graphs() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        for case in 0..400 {
            let (nr, nc) = (1 + next(40) as usize, 1 + next(40) as usize);
            let degree = 1 + (case % 4) as u64;
            let rows: Vec<Vec<u32>> = (0..nr)
                .map(|_| {
                    let mut cols: Vec<u32> = (0..next(degree + 1))
                        .map(|_| next(nc as u64) as u32)
                        .collect();
                    cols.sort_unstable();
                    cols.dedup();
                    cols
                })
                .collect();
            let (row_of_col, col_of_row) = max_matching(&rows, nc);
            for (r, &c) in col_of_row.iter().enumerate() {
                if c != NONE {
                    assert!(rows[r].contains(&c));
                    assert_eq!(row_of_col[c as usize], r as u32);
                }
            }
            let size = col_of_row.iter().filter(|&&c| c != NONE).count();
            let (mut roc, mut cor) = (vec![NONE; nc], vec![NONE; nr]);
            let mut visited = vec![NONE; nc];
            let reference = (0..nr)
                .filter(|&r| augment(r, &rows, &mut roc, &mut cor, &mut visited, r as u32))
                .count();
            assert_eq!(size, reference, "case {case}: {rows:?}");
        }
    }

    #[test]
    fn long_chains_do_not_overflow() {
        let n = 200_000;
        // Row i may take col i or i+1; greedy takes i+1... force long augmenting paths.
        let rows: Vec<Vec<u32>> = (0..n as u32)
            .map(|i| {
                if i + 1 < n as u32 {
                    vec![i + 1, i]
                } else {
                    vec![0]
                }
            })
            .collect();
        let (_, c) = max_matching(&rows, n);
        assert!(c.iter().all(|&x| x != NONE));
        let succ: Vec<Vec<u32>> = (0..n as u32).map(|i| vec![(i + 1) % n as u32]).collect();
        assert_eq!(tarjan(&succ).nodes(), 1);
    }

    #[test]
    fn compressed_lists_match_nested_ones() {
        let mut c = Compressed::with_capacity(3, 4);
        c.push([2, 0, 2]);
        c.sort_last();
        c.push([]);
        c.push([1]);
        assert_eq!(
            (c.nodes(), c.of(0), c.of(1), c.of(2)),
            (3, &[0, 2][..], &[][..], &[1][..])
        );
        assert_eq!(
            max_matching(&c, 3).1,
            max_matching(&vec![vec![0u32, 2], vec![], vec![1]], 3).1
        );
    }

    #[test]
    fn components_come_in_solving_order() {
        // 0 needs 1, 1 and 2 need each other.
        let succ: Vec<Vec<u32>> = vec![vec![1], vec![2], vec![1]];
        let order = tarjan(&succ);
        assert_eq!(
            (order.nodes(), order.of(0), order.of(1)),
            (2, &[1, 2][..], &[0][..])
        );
    }
}
