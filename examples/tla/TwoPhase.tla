------------------------------- MODULE TwoPhase -------------------------------
(***************************************************************************)
(* Two-phase commit, written to reach exactly the states of                *)
(* examples/two_phase_commit.py (the generic checker's model), so that TLC *)
(* and our engine can be compared on the same state graph.                 *)
(*                                                                         *)
(* The shape follows Leslie Lamport's TwoPhase.tla and TCommit.tla in the  *)
(* TLA+ Examples (github.com/tlaplus/Examples, specifications/transaction_ *)
(* commit), rewritten here. It differs from the original in three ways,    *)
(* each to match the Python model transition for transition:               *)
(*  - the resource managers are 1..NumRMs rather than a set of model       *)
(*    values (the .cfg then needs only a number);                          *)
(*  - TMRcvPrepared, RMRcvCommitMsg and RMRcvAbortMsg are enabled only     *)
(*    when they change the state (the original lets them stutter; the      *)
(*    distinct states are the same, the generated states are not);         *)
(*  - CommitOnFirstPrepared models the Python model's deliberately broken  *)
(*    coordinator, which commits on the first Prepared message.            *)
(***************************************************************************)
EXTENDS Naturals

CONSTANTS NumRMs, CommitOnFirstPrepared

RM == 1..NumRMs

VARIABLES
  rmState,     \* rmState[r] is the state of resource manager r
  tmState,     \* the state of the transaction manager (the coordinator)
  tmPrepared,  \* the RMs whose Prepared message the TM has received
  msgs         \* every message ever sent (never lost, re-reading is harmless)

vars == <<rmState, tmState, tmPrepared, msgs>>

Message ==
  [type : {"Prepared"}, rm : RM]  \cup  [type : {"Commit", "Abort"}]

TypeOK ==
  /\ rmState \in [RM -> {"working", "prepared", "committed", "aborted"}]
  /\ tmState \in {"init", "committed", "aborted"}
  /\ tmPrepared \subseteq RM
  /\ msgs \subseteq Message

\* The invariant the Python model checks as "Consistent".
Consistent ==
  \A r1, r2 \in RM : ~ /\ rmState[r1] = "aborted"
                       /\ rmState[r2] = "committed"

Init ==
  /\ rmState = [r \in RM |-> "working"]
  /\ tmState = "init"
  /\ tmPrepared = {}
  /\ msgs = {}

TMRcvPrepared(r) ==
  /\ tmState = "init"
  /\ [type |-> "Prepared", rm |-> r] \in msgs
  /\ r \notin tmPrepared
  /\ tmPrepared' = tmPrepared \cup {r}
  /\ UNCHANGED <<rmState, tmState, msgs>>

TMCommit ==
  /\ tmState = "init"
  /\ \/ tmPrepared = RM
     \/ CommitOnFirstPrepared /\ tmPrepared # {}
  /\ tmState' = "committed"
  /\ msgs' = msgs \cup {[type |-> "Commit"]}
  /\ UNCHANGED <<rmState, tmPrepared>>

TMAbort ==
  /\ tmState = "init"
  /\ tmState' = "aborted"
  /\ msgs' = msgs \cup {[type |-> "Abort"]}
  /\ UNCHANGED <<rmState, tmPrepared>>

RMPrepare(r) ==
  /\ rmState[r] = "working"
  /\ rmState' = [rmState EXCEPT ![r] = "prepared"]
  /\ msgs' = msgs \cup {[type |-> "Prepared", rm |-> r]}
  /\ UNCHANGED <<tmState, tmPrepared>>

RMChooseToAbort(r) ==
  /\ rmState[r] = "working"
  /\ rmState' = [rmState EXCEPT ![r] = "aborted"]
  /\ UNCHANGED <<tmState, tmPrepared, msgs>>

RMRcvCommitMsg(r) ==
  /\ [type |-> "Commit"] \in msgs
  /\ rmState[r] # "committed"
  /\ rmState' = [rmState EXCEPT ![r] = "committed"]
  /\ UNCHANGED <<tmState, tmPrepared, msgs>>

RMRcvAbortMsg(r) ==
  /\ [type |-> "Abort"] \in msgs
  /\ rmState[r] # "aborted"
  /\ rmState' = [rmState EXCEPT ![r] = "aborted"]
  /\ UNCHANGED <<tmState, tmPrepared, msgs>>

Next ==
  \/ TMCommit \/ TMAbort
  \/ \E r \in RM :
       TMRcvPrepared(r) \/ RMPrepare(r) \/ RMChooseToAbort(r)
         \/ RMRcvCommitMsg(r) \/ RMRcvAbortMsg(r)

Spec == Init /\ [][Next]_vars
===============================================================================
