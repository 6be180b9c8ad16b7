//! IR -> Rust tokens for one CasADi Function.
//!
//! The algorithm is put into SSA form (one `let` per instruction, named `v<index>`), then cut into chunks of at most
//! `chunk_size` statements, each an `#[inline(never)]` function: rustc's compile time grows faster than linearly
//! with the size of one function body (DESIGN.md). Inside a chunk values are locals; a value that a later chunk
//! needs is also stored in the caller's work array and loaded there by a `let`.

use crate::ir::{Function, Instr, Op, Sparsity};
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

#[derive(Debug, thiserror::Error)]
pub enum EmitError {
    #[error("{file}: function `{function}`, instruction {index}: register {reg} is read before it is written")]
    Undefined {
        file: String,
        function: String,
        index: usize,
        reg: usize,
    },
    #[error("{file}: function `{function}`: `{name}` is not usable as a Rust identifier (or clashes with `work`)")]
    BadName {
        file: String,
        function: String,
        name: String,
    },
}

/// A float literal that round-trips exactly; negatives in parentheses, specials as `f64` constants.
/// An unsuffixed integer literal (`5`, not `5usize`).
pub fn lit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

pub fn float_tokens(x: f64) -> TokenStream {
    if x.is_nan() {
        quote!(f64::NAN)
    } else if x == f64::INFINITY {
        quote!(f64::INFINITY)
    } else if x == f64::NEG_INFINITY {
        quote!(f64::NEG_INFINITY)
    } else if x.is_sign_negative() {
        let lit = Literal::f64_suffixed(-x);
        quote!((-#lit))
    } else {
        let lit = Literal::f64_suffixed(x);
        quote!(#lit)
    }
}

/// The Rust expression of one operation, with CasADi's semantics (casadi/core/calculus.hpp).
fn op_expr(op: Op, a: &Ident, b: Option<&Ident>) -> TokenStream {
    let b = b.cloned().unwrap_or_else(|| a.clone());
    match op {
        Op::Assign => quote!(#a),
        Op::Add => quote!(#a + #b),
        Op::Sub => quote!(#a - #b),
        Op::Mul => quote!(#a * #b),
        Op::Div => quote!(#a / #b),
        Op::Neg => quote!(-#a),
        Op::Exp => quote!(#a.exp()),
        Op::Log => quote!(#a.ln()),
        Op::Pow | Op::ConstPow => quote!(#a.powf(#b)),
        Op::Sqrt => quote!(#a.sqrt()),
        Op::Sq => quote!(#a * #a),
        Op::Twice => quote!(#a + #a),
        // libm (the Rust port of musl's) rather than the platform's: glibc's sin, cos and sincos save, set and
        // restore the rounding mode on every call, which took 70 % of their time in the wagon's right-hand side
        // (perf, docs/performance.md); both are within 1 ulp
        Op::Sin => quote!(::libm::sin(#a)),
        Op::Cos => quote!(::libm::cos(#a)),
        Op::Tan => quote!(#a.tan()),
        Op::Asin => quote!(#a.asin()),
        Op::Acos => quote!(#a.acos()),
        Op::Atan => quote!(#a.atan()),
        Op::Lt => quote!(if #a < #b { 1.0 } else { 0.0 }),
        Op::Le => quote!(if #a <= #b { 1.0 } else { 0.0 }),
        Op::Eq => quote!(if #a == #b { 1.0 } else { 0.0 }),
        Op::Ne => quote!(if #a != #b { 1.0 } else { 0.0 }),
        Op::Not => quote!(if #a == 0.0 { 1.0 } else { 0.0 }),
        Op::And => quote!(if #a != 0.0 && #b != 0.0 { 1.0 } else { 0.0 }),
        Op::Or => quote!(if #a != 0.0 || #b != 0.0 { 1.0 } else { 0.0 }),
        Op::Floor => quote!(#a.floor()),
        Op::Ceil => quote!(#a.ceil()),
        Op::Fmod => quote!(#a % #b),
        Op::Fabs => quote!(#a.abs()),
        // CasADi: sign(0) = 0 and sign(NaN) = NaN, unlike f64::signum
        Op::Sign => quote!(if #a > 0.0 { 1.0 } else if #a < 0.0 { -1.0 } else { #a }),
        Op::CopySign => quote!(#a.copysign(#b)),
        // CasADi: x == 0 ? 0 : y
        Op::IfElseZero => quote!(if #a == 0.0 { 0.0 } else { #b }),
        Op::Fmin => quote!(#a.min(#b)),
        Op::Fmax => quote!(#a.max(#b)),
        Op::Inv => quote!(1.0 / #a),
        Op::Sinh => quote!(#a.sinh()),
        Op::Cosh => quote!(#a.cosh()),
        Op::Tanh => quote!(#a.tanh()),
        Op::Asinh => quote!(#a.asinh()),
        Op::Acosh => quote!(#a.acosh()),
        Op::Atanh => quote!(#a.atanh()),
        // CasADi atan2(x, y) is C's atan2(x, y): the first argument is the ordinate
        Op::Atan2 => quote!(#a.atan2(#b)),
        Op::Hypot => quote!(#a.hypot(#b)),
        Op::Log1p => quote!(#a.ln_1p()),
        Op::Expm1 => quote!(#a.exp_m1()),
    }
}

enum Kind {
    Const(f64),
    Input(usize, usize),
    Op(Op, Vec<usize>),
    Output(usize, usize, usize),
}

struct Stmt {
    /// SSA id of the value this statement defines (unused for outputs)
    id: usize,
    kind: Kind,
}

pub struct Emitted {
    pub tokens: TokenStream,
    pub n_work: usize,
    pub n_ops: usize,
    pub n_chunks: usize,
}

fn ident_ok(name: &str) -> bool {
    syn::parse_str::<Ident>(name).is_ok() && name != "work" && name != "w" && !name.starts_with('v')
}

pub fn emit_function(f: &Function, chunk_size: usize) -> Result<Emitted, EmitError> {
    let file = f.source.display().to_string();
    let fname = f.name.clone();
    for s in f.inputs.iter().chain(f.outputs.iter()) {
        if !ident_ok(&s.name) {
            return Err(EmitError::BadName {
                file,
                function: fname,
                name: s.name.clone(),
            });
        }
    }
    // ---- SSA ----
    let mut reg: Vec<Option<usize>> = vec![None; f.n_work.max(1)];
    let mut stmts = Vec::with_capacity(f.instructions.len());
    let mut n_ops = 0usize;
    let lookup = |reg: &Vec<Option<usize>>, r: usize, index: usize| -> Result<usize, EmitError> {
        reg.get(r)
            .copied()
            .flatten()
            .ok_or_else(|| EmitError::Undefined {
                file: file.clone(),
                function: fname.clone(),
                index,
                reg: r,
            })
    };
    for (k, ins) in f.instructions.iter().enumerate() {
        let grow = |reg: &mut Vec<Option<usize>>, r: usize| {
            if r >= reg.len() {
                reg.resize(r + 1, None);
            }
        };
        match ins {
            Instr::Const { out, value } => {
                grow(&mut reg, *out);
                reg[*out] = Some(k);
                stmts.push(Stmt {
                    id: k,
                    kind: Kind::Const(*value),
                });
            }
            Instr::Input { out, input, nz } => {
                grow(&mut reg, *out);
                reg[*out] = Some(k);
                stmts.push(Stmt {
                    id: k,
                    kind: Kind::Input(*input, *nz),
                });
            }
            Instr::Output { output, nz, arg } => {
                let a = lookup(&reg, *arg, k)?;
                stmts.push(Stmt {
                    id: k,
                    kind: Kind::Output(*output, *nz, a),
                });
            }
            Instr::Op { op, out, args } => {
                // the IR reader checked the arity (CasADi lists both registers even for unary operations)
                let arity = op.arity();
                let mut ssa_args = Vec::with_capacity(arity);
                for r in &args[..arity] {
                    ssa_args.push(lookup(&reg, *r, k)?);
                }
                grow(&mut reg, *out);
                reg[*out] = Some(k);
                n_ops += 1;
                stmts.push(Stmt {
                    id: k,
                    kind: Kind::Op(*op, ssa_args),
                });
            }
        }
    }

    // ---- chunks and cross-chunk values ----
    let chunk_size = chunk_size.max(1);
    let n_chunks = stmts.len().div_ceil(chunk_size).max(1);
    let chunk_of = |pos: usize| pos / chunk_size;
    let n_ids = f.instructions.len();
    let mut def_chunk = vec![usize::MAX; n_ids];
    for (pos, s) in stmts.iter().enumerate() {
        if !matches!(s.kind, Kind::Output(..)) {
            def_chunk[s.id] = chunk_of(pos);
        }
    }
    let mut slot: Vec<Option<usize>> = vec![None; n_ids];
    let mut imports: Vec<Vec<usize>> = vec![Vec::new(); n_chunks];
    let mut imported = vec![usize::MAX; n_ids]; // last chunk that imported the value
    let mut n_slots = 0usize;
    for (pos, s) in stmts.iter().enumerate() {
        let c = chunk_of(pos);
        let uses: Vec<usize> = match &s.kind {
            Kind::Op(_, a) => a.clone(),
            Kind::Output(_, _, a) => vec![*a],
            _ => vec![],
        };
        for u in uses {
            if def_chunk[u] != c {
                if slot[u].is_none() {
                    slot[u] = Some(n_slots);
                    n_slots += 1;
                }
                if imported[u] != c {
                    imported[u] = c;
                    imports[c].push(u);
                }
            }
        }
    }

    let v = |id: usize| format_ident!("v{}", id);
    let in_names: Vec<Ident> = f
        .inputs
        .iter()
        .map(|s| Ident::new(&s.name, Span::call_site()))
        .collect();
    let out_names: Vec<Ident> = f
        .outputs
        .iter()
        .map(|s| Ident::new(&s.name, Span::call_site()))
        .collect();
    let in_lens: Vec<usize> = f.inputs.iter().map(|s| s.nnz).collect();
    let out_lens: Vec<usize> = f.outputs.iter().map(|s| s.nnz).collect();
    let n_work = n_slots;

    // outputs never written by the algorithm are structural zeros of a dense output: zero them
    let mut written: Vec<Vec<bool>> = f.outputs.iter().map(|s| vec![false; s.nnz]).collect();
    for s in &stmts {
        if let Kind::Output(o, nz, _) = s.kind {
            if let Some(w) = written.get_mut(o).and_then(|w| w.get_mut(nz)) {
                *w = true;
            }
        }
    }
    let mut zero_fill = Vec::new();
    for (o, w) in written.iter().enumerate() {
        let name = &out_names[o];
        for (nz, done) in w.iter().enumerate() {
            if !done {
                zero_fill.push({
                    let nz = lit(nz);
                    quote!(#name[#nz] = 0.0;)
                });
            }
        }
    }

    let params: Vec<TokenStream> = in_names
        .iter()
        .zip(&in_lens)
        .map(|(n, l)| {
            let l = lit(*l);
            quote!(#n: &[f64; #l])
        })
        .chain(out_names.iter().zip(&out_lens).map(|(n, l)| {
            let l = lit(*l);
            quote!(#n: &mut [f64; #l])
        }))
        .collect();
    let args: Vec<TokenStream> = in_names
        .iter()
        .chain(out_names.iter())
        .map(|n| quote!(#n))
        .collect();

    // a sine and a cosine of the same value in one chunk: one `libm::sincos` at the first of the two, which
    // defines both (the second statement then only stores its value if a later chunk needs it)
    let mut sincos_at: std::collections::HashMap<usize, (usize, usize)> = Default::default();
    let mut sincos_done = vec![false; n_ids];
    {
        let mut first: std::collections::HashMap<(usize, bool), usize> = Default::default();
        for (pos, s) in stmts.iter().enumerate() {
            if let Kind::Op(op @ (Op::Sin | Op::Cos), a) = &s.kind {
                let is_sin = *op == Op::Sin;
                if let Some(&other) = first.get(&(a[0], !is_sin)) {
                    if chunk_of(other) == chunk_of(pos) && !sincos_at.contains_key(&other) {
                        let (sin_id, cos_id) = if is_sin {
                            (s.id, stmts[other].id)
                        } else {
                            (stmts[other].id, s.id)
                        };
                        sincos_at.insert(other, (sin_id, cos_id));
                        sincos_done[s.id] = true;
                        continue;
                    }
                }
                first.entry((a[0], is_sin)).or_insert(pos);
            }
        }
    }
    let mut chunk_fns = Vec::new();
    let mut chunk_calls = Vec::new();
    for (c, chunk_imports) in imports.iter().enumerate().take(n_chunks) {
        let mut body = Vec::new();
        for &u in chunk_imports {
            let s = lit(slot[u].expect("imported values have slots"));
            let id = v(u);
            body.push(quote!(let #id = w[#s];));
        }
        let lo = c * chunk_size;
        let hi = ((c + 1) * chunk_size).min(stmts.len());
        for (pos, s) in stmts.iter().enumerate().take(hi).skip(lo) {
            let id = v(s.id);
            match &s.kind {
                Kind::Op(_, a) if sincos_at.contains_key(&pos) => {
                    let (si, ci) = sincos_at[&pos];
                    let (x, vs, vc) = (v(a[0]), v(si), v(ci));
                    body.push(quote!(let (#vs, #vc): (f64, f64) = ::libm::sincos(#x);));
                }
                Kind::Op(..) if sincos_done[s.id] => {}
                Kind::Const(x) => {
                    let t = float_tokens(*x);
                    body.push(quote!(let #id: f64 = #t;));
                }
                Kind::Input(i, nz) => {
                    let n = &in_names[*i];
                    let nz = lit(*nz);
                    body.push(quote!(let #id = #n[#nz];));
                }
                Kind::Op(op, a) => {
                    let x = v(a[0]);
                    let y = a.get(1).map(|&b| v(b));
                    let e = op_expr(*op, &x, y.as_ref());
                    body.push(quote!(let #id: f64 = #e;));
                }
                Kind::Output(o, nz, a) => {
                    let n = &out_names[*o];
                    let x = v(*a);
                    let nz = lit(*nz);
                    body.push(quote!(#n[#nz] = #x;));
                }
            }
            if !matches!(s.kind, Kind::Output(..)) {
                if let Some(sl) = slot[s.id].map(lit) {
                    body.push(quote!(w[#sl] = #id;));
                }
            }
        }
        let cname = format_ident!("chunk_{}", c);
        chunk_fns.push(quote! {
            #[inline(never)]
            #[allow(unused_variables, clippy::too_many_arguments)]
            fn #cname(#(#params,)* w: &mut [f64; N_WORK]) {
                #(#body)*
            }
        });
        chunk_calls.push(quote!(#cname(#(#args,)* work);));
    }

    // ---- constants describing the function ----
    let mut consts = Vec::new();
    let n_instr_l = lit(f.instructions.len());
    let (n_ops_l, n_work_l, n_chunks_l) = (lit(n_ops), lit(n_work), lit(n_chunks));
    consts.push(quote! {
        /// Number of CasADi instructions (inputs, constants, operations, outputs) this function was emitted from.
        pub const N_INSTRUCTIONS: usize = #n_instr_l;
        /// Number of arithmetic operations.
        pub const N_OPS: usize = #n_ops_l;
        /// Length of the work array the caller provides (values passed between chunks).
        pub const N_WORK: usize = #n_work_l;
        /// Number of `#[inline(never)]` chunks the body is cut into.
        pub const N_CHUNKS: usize = #n_chunks_l;
    });
    for s in &f.inputs {
        let c = format_ident!("{}_LEN", s.name.to_uppercase());
        let l = lit(s.nnz);
        let doc = format!(
            "Number of entries of input `{}` ({} x {}).",
            s.name, s.nrow, s.ncol
        );
        consts.push(quote!(#[doc = #doc] pub const #c: usize = #l;));
    }
    for s in &f.outputs {
        consts.push(sparsity_consts(s));
    }
    let name_len_list = |args: &[Sparsity]| -> Vec<TokenStream> {
        args.iter()
            .map(|s| {
                let n = &s.name;
                let l = lit(s.nnz);
                quote!((#n, #l))
            })
            .collect()
    };
    let in_list = name_len_list(&f.inputs);
    let out_list = name_len_list(&f.outputs);
    let dyn_in: Vec<TokenStream> = (0..f.inputs.len())
        .map(|i| {
            let i = lit(i);
            quote!(inputs[#i].try_into().unwrap())
        })
        .collect();
    let n_out = f.outputs.len();
    let (n_in_l, n_out_l) = (lit(f.inputs.len()), lit(n_out));
    let dyn_out_split: Vec<TokenStream> = (0..n_out)
        .map(|i| {
            let n = format_ident!("o{}", i);
            quote!(let #n = iter.next().unwrap();)
        })
        .collect();
    let dyn_out: Vec<TokenStream> = (0..n_out)
        .map(|i| {
            let n = format_ident!("o{}", i);
            quote!((&mut **#n).try_into().unwrap())
        })
        .collect();

    let eval_doc = format!(
        "Evaluates `{}`: {} operations in {} chunk(s). Inputs and outputs are the nonzeros of each argument in \
         CasADi's column-major (CSC) order; `work` is scratch of length [`N_WORK`], owned by the caller.",
        f.name, n_ops, n_chunks
    );
    let tokens = quote! {
        #(#consts)*
        /// Inputs (name, number of entries), in call order.
        pub const INPUTS: [(&str, usize); #n_in_l] = [#(#in_list),*];
        /// Outputs (name, number of stored entries), in call order.
        pub const OUTPUTS: [(&str, usize); #n_out_l] = [#(#out_list),*];

        #[doc = #eval_doc]
        #[inline]
        pub fn eval(#(#params,)* work: &mut [f64; N_WORK]) {
            #(#zero_fill)*
            #(#chunk_calls)*
        }

        /// [`eval`] on slices; the caller (`crate::FunctionInfo::call`) has checked every length.
        pub(crate) fn eval_dyn(inputs: &[&[f64]], outputs: &mut [&mut [f64]], work: &mut [f64]) {
            let mut iter = outputs.iter_mut();
            #(#dyn_out_split)*
            eval(#(#dyn_in,)* #(#dyn_out,)* work.try_into().unwrap());
        }

        #(#chunk_fns)*
    };
    Ok(Emitted {
        tokens,
        n_work,
        n_ops,
        n_chunks,
    })
}

fn sparsity_consts(s: &Sparsity) -> TokenStream {
    let up = s.name.to_uppercase();
    let nrow = format_ident!("{}_NROW", up);
    let ncol = format_ident!("{}_NCOL", up);
    let nnz = format_ident!("{}_NNZ", up);
    let colind = format_ident!("{}_COLIND", up);
    let row = format_ident!("{}_ROW", up);
    let (r, c, z) = (lit(s.nrow), lit(s.ncol), lit(s.nnz));
    let nc1 = lit(s.ncol + 1);
    let ci: Vec<Literal> = s.colind.iter().map(|&x| lit(x)).collect();
    let ro: Vec<Literal> = s.row.iter().map(|&x| lit(x)).collect();
    let doc = format!(
        "Output `{}`: {} x {} with {} stored entries{} (CSC: column j holds rows `{}_ROW[{}_COLIND[j]..{}_COLIND[j+1]]`).",
        s.name,
        s.nrow,
        s.ncol,
        s.nnz,
        if s.is_dense() { ", dense" } else { "" },
        up,
        up,
        up
    );
    quote! {
        #[doc = #doc]
        pub const #nrow: usize = #r;
        pub const #ncol: usize = #c;
        pub const #nnz: usize = #z;
        pub const #colind: [usize; #nc1] = [#(#ci),*];
        pub const #row: [usize; #z] = [#(#ro),*];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::{Function, Instr, Op, Sparsity};

    fn sp(name: &str, n: usize) -> Sparsity {
        Sparsity {
            name: name.into(),
            nrow: n,
            ncol: 1,
            nnz: n,
            colind: vec![0, n],
            row: (0..n).collect(),
        }
    }

    fn func(instructions: Vec<Instr>) -> Function {
        Function {
            name: "t".into(),
            casadi_version: "test".into(),
            n_work: 2,
            inputs: vec![sp("x", 1)],
            outputs: vec![sp("y", 1)],
            instructions,
            source: "test.json".into(),
        }
    }

    #[test]
    fn float_literals_round_trip_exactly() {
        for x in [
            0.1,
            1.0 / 3.0,
            -2.5e-300,
            1.7976931348623157e308,
            5e-324,
            -0.0,
            0.0,
            123_456_789.123_456_79, // the nearest f64 to 123456789.123456789
        ] {
            let t = float_tokens(x).to_string().replace(' ', "");
            let s = t
                .trim_start_matches("(-")
                .trim_end_matches(')')
                .trim_end_matches("f64");
            let mut y: f64 = s.parse().unwrap();
            if t.starts_with("(-") {
                y = -y;
            }
            assert_eq!(y.to_bits(), x.to_bits(), "{x:e} emitted as {t}");
        }
        assert_eq!(
            float_tokens(f64::NAN).to_string().replace(' ', ""),
            "f64::NAN"
        );
        assert_eq!(
            float_tokens(f64::NEG_INFINITY).to_string().replace(' ', ""),
            "f64::NEG_INFINITY"
        );
    }

    #[test]
    fn sign_keeps_zero() {
        // CasADi's sign(0) = 0; f64::signum(0.0) = 1 must not be emitted
        let a = Ident::new("a", Span::call_site());
        let e = op_expr(Op::Sign, &a, None).to_string();
        assert!(!e.contains("signum") && e.contains("else { a }"), "{e}");
    }

    /// A sine and a cosine of one value in one chunk become one `libm::sincos`; a second sine of it, and a cosine
    /// in a later chunk, stay single calls (the later chunk imports the value, not the pair).
    #[test]
    fn sine_and_cosine_pair_within_a_chunk() {
        let op = |op: Op, out: usize, a: usize, b: usize| Instr::Op {
            op,
            out,
            args: vec![a, b],
        };
        let ins = vec![
            Instr::Input {
                out: 0,
                input: 0,
                nz: 0,
            },
            op(Op::Sin, 1, 0, 0),
            op(Op::Cos, 2, 0, 0),
            op(Op::Sin, 3, 0, 0),
            // chunk 1
            op(Op::Cos, 4, 0, 0),
            op(Op::Add, 5, 1, 2),
            op(Op::Add, 6, 5, 3),
            op(Op::Add, 7, 6, 4),
            Instr::Output {
                output: 0,
                nz: 0,
                arg: 7,
            },
        ];
        let em = emit_function(&func(ins), 4).unwrap();
        let code = em.tokens.to_string().replace(' ', "");
        let count = |pat: &str| code.matches(pat).count();
        assert_eq!(count("::libm::sincos(v0)"), 1, "{code}");
        assert_eq!(
            count("let(v1,v2):(f64,f64)=::libm::sincos(v0);"),
            1,
            "{code}"
        );
        assert_eq!(count("::libm::sin(v0)"), 1, "the second sine: {code}");
        assert_eq!(count("::libm::cos(v0)"), 1, "the cosine in chunk 1: {code}");
        // the pair's values that chunk 1 needs go through the work array, each stored once
        assert_eq!(em.n_chunks, 3);
        assert_eq!(count("=v1;") + count("=v2;") + count("=v3;"), 3, "{code}");
    }

    #[test]
    fn chunks_pass_values_through_work() {
        let mut ins = vec![Instr::Input {
            out: 0,
            input: 0,
            nz: 0,
        }];
        for k in 0..9 {
            ins.push(Instr::Op {
                op: Op::Twice,
                out: 0,
                args: vec![0, 0],
            });
            let _ = k;
        }
        ins.push(Instr::Output {
            output: 0,
            nz: 0,
            arg: 0,
        });
        let em = emit_function(&func(ins), 3).unwrap();
        assert_eq!(em.n_chunks, 4);
        assert!(em.n_work >= 3, "each chunk hands its last value on");
    }
}
