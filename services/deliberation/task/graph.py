"""The MAXQ task graph of the memory game (ours; consistent with the paper, NOTES.md §2).

::

    Root
    ├── Celebrate ── CelebrateMatch ── SayCelebrateMatch ── celebrate_match
    ├── Encourage ─┬ Comfort ───────── SayComfort ───────── encourage_miss
    │              └ KeepGoing ─────── SayKeepGoing ─────── encourage_keep_going
    ├── Instruct ──┬ FlipCards ─────── SayFlipCards ─────── instruct_flip_cards
    │              ├ FlipSecond ────── SayFlipSecond ────── instruct_flip_second
    │              ├ FlipBack ──────── SayFlipBack ──────── instruct_flip_back
    │              ├ RemovePair ────── SayRemovePair ────── instruct_remove_pair
    │              └ Reengage ──────── SayReengage ──────── instruct_reengage
    └── Help ──────┬ Recall ────────── SayRecall ───────── help_recall_known | help_recall_unknown
                   ├ Identify ──────── SayIdentify ─────── help_identify
                   ├ Localise ──────── SayLocalise ─────── help_localise_known | help_localise_unknown
                   └ Hint ──────────── SayHint ─────────── help_hint

Terminations. Every decision state is "just after the person did something", so no predicate
of the state alone can tell a sub-task that has acted from one about to act. Sub-tasks below the
Root therefore end when their child completes (``Task.persist``), except that Instruct persists
while the person does not respond (``human_act == idle``: it instructs again, and the emotion
state machine makes the repetition sad) and Help persists while a question is still heard (a
misheard or wrongly answered question is answered again). The Root ends with the game.

State abstractions (per edge, Dietterich's safe kinds):

- Root: ``(human_act, face_up, match, stressed)``: what the person did, the board, and whether
  the person is stressed (the only user-state distinction stage 2 needs).
- Celebrate, Encourage, each 2nd- and 3rd-level task: their child's completion always ends
  them, so C is 0 and stored as one entry (Dietterich's "termination" abstraction).
- Instruct: ``(human_act, face_up, match)``; card identities, the answer and the user state
  are irrelevant (the paper's own example: instructing to flip back ignores card identities).
- Help: ``(human_act, answer_known)``.
- Primitives: ``(human_act, face_up, match, answer_known)``: what makes a line desired; and
  for the two lines whose desirability depends on the robot's previous line, whether that
  line makes this one a repetition: ``celebrate_match`` after a celebration (not twice in a
  row) and ``help_hint`` after the answer to the question heard (a hint is then fine too).
  Without that flag the two ``V`` entries pooled a desired and an undesired case (-1 and -21),
  which is not a safe abstraction.
"""

from __future__ import annotations

from services.deliberation.maxq.graph import Primitive, Task, TaskGraph
from services.deliberation.task.spaces import (
    ANSWER_KNOWN,
    ANSWERS,
    FACE_UP,
    HUMAN_ACT,
    HUMAN_ACTS,
    LAST_ROBOT,
    MATCH,
    PRIMITIVES,
    QUESTION_IDS,
    USER_STATE,
    A,
    H,
    U,
)

GRAPH_VERSION = "memory-game-3"
SECOND_LEVEL: dict[str, dict[str, tuple[str, ...]]] = {
    "Celebrate": {"CelebrateMatch": ("celebrate_match",)},
    "Encourage": {"Comfort": ("encourage_miss",), "KeepGoing": ("encourage_keep_going",)},
    "Instruct": {
        "FlipCards": ("instruct_flip_cards",),
        "FlipSecond": ("instruct_flip_second",),
        "FlipBack": ("instruct_flip_back",),
        "RemovePair": ("instruct_remove_pair",),
        "Reengage": ("instruct_reengage",),
    },
    "Help": {
        "Recall": ("help_recall_known", "help_recall_unknown"),
        "Identify": ("help_identify",),
        "Localise": ("help_localise_known", "help_localise_unknown"),
        "Hint": ("help_hint",),
    },
}
_IDLE = H["idle"]


def _never(s) -> bool:
    return False


def _none(s) -> tuple:
    return ()


def _root_key(s) -> tuple:
    return (int(s[HUMAN_ACT]), int(s[FACE_UP]), int(s[MATCH]), int(s[USER_STATE]) == U["stressed"])


def _board_key(s) -> tuple:
    return (int(s[HUMAN_ACT]), int(s[FACE_UP]), int(s[MATCH]))


def _help_key(s) -> tuple:
    return (int(s[HUMAN_ACT]), int(s[ANSWER_KNOWN]))


def _line_key(s) -> tuple:
    return (int(s[HUMAN_ACT]), int(s[FACE_UP]), int(s[MATCH]), int(s[ANSWER_KNOWN]))


def _answer_heard(s) -> int | None:
    heard = HUMAN_ACTS[int(s[HUMAN_ACT])]
    return A[ANSWERS[heard][bool(s[ANSWER_KNOWN])]] if heard in ANSWERS else None


def _celebrate_key(s) -> tuple:
    return (*_line_key(s), _after_celebrate(s))


def _hint_key(s) -> tuple:
    return (*_line_key(s), _after_answer(s))


_PRIMITIVE_KEYS = {"celebrate_match": (_celebrate_key, "line+after-celebrate"),
                   "help_hint": (_hint_key, "line+after-answer")}

# What each function above reads of the observation (``Task.reads``: lets a MAXQ agent
# memoise a sub-task's value across states that differ only elsewhere; checked exhaustively
# in tests/unit/task/test_task_graph_reads.py).
def _after_celebrate(s) -> bool:
    return int(s[LAST_ROBOT]) == A["celebrate_match"]


def _after_answer(s) -> bool:
    return int(s[LAST_ROBOT]) == _answer_heard(s)


_LINE = (HUMAN_ACT, FACE_UP, MATCH, ANSWER_KNOWN)
READS = {_never: (), _none: (), _root_key: (HUMAN_ACT, FACE_UP, MATCH, USER_STATE),
         _board_key: (HUMAN_ACT, FACE_UP, MATCH), _help_key: (HUMAN_ACT, ANSWER_KNOWN), _line_key: _LINE,
         _celebrate_key: (*_LINE, _after_celebrate), _hint_key: (*_LINE, _after_answer)}


def memory_game_graph() -> TaskGraph:
    """The task graph (see the module docstring)."""
    tasks: list[Task] = []
    persist = {
        "Celebrate": _never,
        "Encourage": _never,
        "Instruct": lambda s: int(s[HUMAN_ACT]) == _IDLE,
        "Help": lambda s: int(s[HUMAN_ACT]) in QUESTION_IDS,
    }
    first_abstract = {"Celebrate": _none, "Encourage": _none, "Instruct": _board_key, "Help": _help_key}
    for family, subs in SECOND_LEVEL.items():
        tasks.append(Task(family, tuple(subs), _never, abstract=first_abstract[family], level=1, persist=persist[family],
                          abstraction_id=f"{GRAPH_VERSION}/{family}", description=f"behaviour family {family}",
                          reads=READS[first_abstract[family]]))
        for sub, prims in subs.items():
            tasks.append(Task(sub, (f"Say{sub}",), _never, abstract=_none, level=2, persist=_never,
                              abstraction_id=f"{GRAPH_VERSION}/{sub}", reads=()))
            tasks.append(Task(f"Say{sub}", prims, _never, abstract=_none, level=3, persist=_never,
                              abstraction_id=f"{GRAPH_VERSION}/Say{sub}", description="evokes primitives only",
                              reads=()))
    tasks.insert(0, Task("Root", tuple(SECOND_LEVEL), _never, abstract=_root_key, level=0,
                         abstraction_id=f"{GRAPH_VERSION}/Root", description="the memory game",
                         reads=READS[_root_key]))
    primitives = []
    for i, p in enumerate(PRIMITIVES):
        key, label = _PRIMITIVE_KEYS.get(p.name, (_line_key, "line"))
        primitives.append(Primitive(p.name, i, abstract=key, abstraction_id=f"{GRAPH_VERSION}/{label}",
                                    description=f"{p.behaviour} ({p.variant or 'any'})", reads=READS[key]))
    return TaskGraph("Root", tasks, primitives, name=GRAPH_VERSION)
