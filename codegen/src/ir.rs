//! The JSON IR written by `model/threepiece_model/export.py`.

use serde::Deserialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Sparsity pattern in compressed column storage, as CasADi gives it.
#[derive(Debug, Clone, Deserialize)]
pub struct Sparsity {
    pub name: String,
    pub nrow: usize,
    pub ncol: usize,
    pub nnz: usize,
    pub colind: Vec<usize>,
    pub row: Vec<usize>,
}

impl Sparsity {
    /// True when every entry of the matrix is stored.
    pub fn is_dense(&self) -> bool {
        self.nnz == self.nrow * self.ncol
    }
}

/// Declares [`Op`]: the CasADi operations threepiece-codegen emits, with their names (as in `casadi.OP_<NAME>`) and
/// arities.
macro_rules! casadi_ops {
    ($($variant:ident = $name:literal / $arity:literal),* $(,)?) => {
        /// A CasADi SX operation (`casadi.OP_<NAME>`) that the generator supports.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Op {
            $($variant),*
        }

        impl Op {
            /// Every supported operation.
            pub const ALL: &'static [Op] = &[$(Op::$variant),*];

            /// CasADi's name of the operation, without the `OP_` prefix.
            pub fn name(self) -> &'static str {
                match self {
                    $(Op::$variant => $name),*
                }
            }

            /// Number of arguments (CasADi's IR lists two registers even for unary operations).
            pub fn arity(self) -> usize {
                match self {
                    $(Op::$variant => $arity),*
                }
            }

            /// The operation of CasADi name `name`, or None when the generator does not support it.
            pub fn from_name(name: &str) -> Option<Op> {
                match name {
                    $($name => Some(Op::$variant),)*
                    _ => None,
                }
            }
        }
    };
}

casadi_ops! {
    Assign = "ASSIGN" / 1,
    Add = "ADD" / 2,
    Sub = "SUB" / 2,
    Mul = "MUL" / 2,
    Div = "DIV" / 2,
    Neg = "NEG" / 1,
    Exp = "EXP" / 1,
    Log = "LOG" / 1,
    Pow = "POW" / 2,
    ConstPow = "CONSTPOW" / 2,
    Sqrt = "SQRT" / 1,
    Sq = "SQ" / 1,
    Twice = "TWICE" / 1,
    Sin = "SIN" / 1,
    Cos = "COS" / 1,
    Tan = "TAN" / 1,
    Asin = "ASIN" / 1,
    Acos = "ACOS" / 1,
    Atan = "ATAN" / 1,
    Lt = "LT" / 2,
    Le = "LE" / 2,
    Eq = "EQ" / 2,
    Ne = "NE" / 2,
    Not = "NOT" / 1,
    And = "AND" / 2,
    Or = "OR" / 2,
    Floor = "FLOOR" / 1,
    Ceil = "CEIL" / 1,
    Fmod = "FMOD" / 2,
    Fabs = "FABS" / 1,
    Sign = "SIGN" / 1,
    CopySign = "COPYSIGN" / 2,
    IfElseZero = "IF_ELSE_ZERO" / 2,
    Fmin = "FMIN" / 2,
    Fmax = "FMAX" / 2,
    Inv = "INV" / 1,
    Sinh = "SINH" / 1,
    Cosh = "COSH" / 1,
    Tanh = "TANH" / 1,
    Asinh = "ASINH" / 1,
    Acosh = "ACOSH" / 1,
    Atanh = "ATANH" / 1,
    Atan2 = "ATAN2" / 2,
    Hypot = "HYPOT" / 2,
    Log1p = "LOG1P" / 1,
    Expm1 = "EXPM1" / 1,
}

/// One instruction of CasADi's SX algorithm, in work-vector registers.
#[derive(Debug, Clone)]
pub enum Instr {
    /// `w[out] = constant`
    Const { out: usize, value: f64 },
    /// `w[out] = input[input][nz]`
    Input { out: usize, input: usize, nz: usize },
    /// `output[output][nz] = w[arg]`
    Output {
        output: usize,
        nz: usize,
        arg: usize,
    },
    /// `w[out] = op(w[args...])`
    Op {
        op: Op,
        out: usize,
        args: Vec<usize>,
    },
}

#[derive(Debug, Clone)]
pub struct Function {
    pub name: String,
    pub casadi_version: String,
    pub n_work: usize,
    pub inputs: Vec<Sparsity>,
    pub outputs: Vec<Sparsity>,
    pub instructions: Vec<Instr>,
    pub source: PathBuf,
}

impl Function {
    /// The function with input `name` replaced by the constants `values` (one per stored entry) and removed from
    /// its inputs: the fixed-model build, in which rustc folds the parameters into the arithmetic.
    pub fn fold_input(&self, name: &str, values: &[f64]) -> Result<Function, IrError> {
        let bad = |expected: String| IrError::Field {
            file: self.source.clone(),
            field: format!("inputs.{name}"),
            expected,
        };
        let idx = self
            .inputs
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| bad("an input of this name".into()))?;
        if self.inputs[idx].nnz != values.len() {
            return Err(bad(format!(
                "{} values for its {} entries",
                self.inputs[idx].nnz, self.inputs[idx].nnz
            )));
        }
        let instructions = self
            .instructions
            .iter()
            .map(|ins| match *ins {
                Instr::Input { out, input, nz } if input == idx => Instr::Const {
                    out,
                    value: values[nz],
                },
                Instr::Input { out, input, nz } if input > idx => Instr::Input {
                    out,
                    input: input - 1,
                    nz,
                },
                ref other => other.clone(),
            })
            .collect();
        let mut inputs = self.inputs.clone();
        inputs.remove(idx);
        Ok(Function {
            inputs,
            instructions,
            ..self.clone()
        })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum IrError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: not valid JSON: {source}")]
    Json {
        file: PathBuf,
        source: serde_json::Error,
    },
    #[error("{}: instruction {index}: CasADi operation OP_{op} is not supported by threepiece-codegen (supported: {supported})", file.display())]
    UnsupportedOp {
        file: PathBuf,
        index: usize,
        op: String,
        supported: String,
    },
    #[error("{}: instruction {index}: OP_{op} expects {expected} argument(s), got {got}", file.display())]
    Arity {
        file: PathBuf,
        index: usize,
        op: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{file}: field `{field}`: {expected}")]
    Field {
        file: PathBuf,
        field: String,
        expected: String,
    },
}

fn field<'a>(v: &'a Value, file: &Path, name: &str) -> Result<&'a Value, IrError> {
    v.get(name).ok_or_else(|| IrError::Field {
        file: file.to_path_buf(),
        field: name.to_string(),
        expected: "present".into(),
    })
}

pub fn read_json(path: &Path) -> Result<Value, IrError> {
    let text = std::fs::read_to_string(path).map_err(|source| IrError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| IrError::Json {
        file: path.to_path_buf(),
        source,
    })
}

fn parse_instr(v: &Value, file: &Path, k: usize) -> Result<Instr, IrError> {
    let bad = |what: &str| IrError::Field {
        file: file.to_path_buf(),
        field: format!("instructions[{k}]"),
        expected: what.to_string(),
    };
    let arr = v.as_array().ok_or_else(|| bad("an array [op, ...]"))?;
    let op = arr
        .first()
        .and_then(Value::as_str)
        .ok_or_else(|| bad("an operation name first"))?;
    let int = |i: usize| -> Result<usize, IrError> {
        arr.get(i)
            .and_then(Value::as_u64)
            .map(|x| x as usize)
            .ok_or_else(|| bad("integer register indices"))
    };
    Ok(match op {
        "CONST" => {
            let s = arr
                .get(2)
                .and_then(Value::as_str)
                .ok_or_else(|| bad("a constant as a repr string"))?;
            let value = parse_repr(s).ok_or_else(|| bad("a float constant (Python repr)"))?;
            Instr::Const {
                out: int(1)?,
                value,
            }
        }
        "INPUT" => Instr::Input {
            out: int(1)?,
            input: int(2)?,
            nz: int(3)?,
        },
        "OUTPUT" => Instr::Output {
            output: int(1)?,
            nz: int(2)?,
            arg: int(3)?,
        },
        name => {
            let op = Op::from_name(name).ok_or_else(|| IrError::UnsupportedOp {
                file: file.to_path_buf(),
                index: k,
                op: name.to_string(),
                supported: Op::ALL
                    .iter()
                    .map(|o| o.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
            let mut args = Vec::new();
            for i in 2..arr.len() {
                args.push(int(i)?);
            }
            if args.len() < op.arity() {
                return Err(IrError::Arity {
                    file: file.to_path_buf(),
                    index: k,
                    op: op.name(),
                    expected: op.arity(),
                    got: args.len(),
                });
            }
            Instr::Op {
                op,
                out: int(1)?,
                args,
            }
        }
    })
}

/// Python's `repr` of a float: a decimal that round-trips, or `nan`, `inf`, `-inf`.
pub fn parse_repr(s: &str) -> Option<f64> {
    match s {
        "nan" => Some(f64::NAN),
        "inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        _ => s.parse::<f64>().ok(),
    }
}

pub fn read_function(path: &Path) -> Result<Function, IrError> {
    let v = read_json(path)?;
    let sp = |name: &str| -> Result<Vec<Sparsity>, IrError> {
        serde_json::from_value(field(&v, path, name)?.clone()).map_err(|source| IrError::Json {
            file: path.to_path_buf(),
            source,
        })
    };
    let s = |name: &str| -> Result<String, IrError> {
        field(&v, path, name)?
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| IrError::Field {
                file: path.to_path_buf(),
                field: name.into(),
                expected: "a string".into(),
            })
    };
    let instrs = field(&v, path, "instructions")?
        .as_array()
        .ok_or_else(|| IrError::Field {
            file: path.to_path_buf(),
            field: "instructions".into(),
            expected: "an array".into(),
        })?;
    let mut instructions = Vec::with_capacity(instrs.len());
    for (k, i) in instrs.iter().enumerate() {
        instructions.push(parse_instr(i, path, k)?);
    }
    Ok(Function {
        name: s("function")?,
        casadi_version: s("casadi_version")?,
        n_work: field(&v, path, "n_work")?.as_u64().unwrap_or(0) as usize,
        inputs: sp("inputs")?,
        outputs: sp("outputs")?,
        instructions,
        source: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_op_name_round_trips() {
        for &op in Op::ALL {
            assert_eq!(Op::from_name(op.name()), Some(op));
        }
        assert_eq!(Op::from_name("ERF"), None);
    }

    #[test]
    fn unsupported_operation_is_named() {
        let v: Value = serde_json::json!(["ERF", 1, 0, 0]);
        let err = parse_instr(&v, Path::new("test.json"), 1)
            .expect_err("ERF is not supported")
            .to_string();
        assert!(
            err.contains("OP_ERF") && err.contains("test.json") && err.contains("instruction 1"),
            "{err}"
        );
    }

    #[test]
    fn missing_argument_is_an_arity_error() {
        let v: Value = serde_json::json!(["ADD", 1, 0]);
        let err = parse_instr(&v, Path::new("test.json"), 3).expect_err("ADD needs two arguments");
        assert!(
            matches!(
                err,
                IrError::Arity {
                    expected: 2,
                    got: 1,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn folding_an_input_turns_its_reads_into_constants() {
        let sp = |name: &str, nnz: usize| Sparsity {
            name: name.into(),
            nrow: nnz,
            ncol: 1,
            nnz,
            colind: vec![0, nnz],
            row: (0..nnz).collect(),
        };
        let f = Function {
            name: "f".into(),
            casadi_version: "x".into(),
            n_work: 3,
            inputs: vec![sp("x", 1), sp("p", 2), sp("y", 1)],
            outputs: vec![sp("out", 1)],
            instructions: vec![
                Instr::Input {
                    out: 0,
                    input: 1,
                    nz: 1,
                },
                Instr::Input {
                    out: 1,
                    input: 2,
                    nz: 0,
                },
                Instr::Op {
                    op: Op::Mul,
                    out: 2,
                    args: vec![0, 1],
                },
                Instr::Output {
                    output: 0,
                    nz: 0,
                    arg: 2,
                },
            ],
            source: PathBuf::from("t.json"),
        };
        let g = f.fold_input("p", &[3.0, 5.0]).unwrap();
        assert_eq!(
            g.inputs.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
            ["x", "y"]
        );
        assert!(matches!(g.instructions[0], Instr::Const { out: 0, value } if value == 5.0));
        // the input after p moves down
        assert!(matches!(
            g.instructions[1],
            Instr::Input {
                out: 1,
                input: 1,
                nz: 0
            }
        ));
        assert!(f.fold_input("p", &[1.0]).is_err());
        assert!(f.fold_input("q", &[1.0, 2.0]).is_err());
    }
}
