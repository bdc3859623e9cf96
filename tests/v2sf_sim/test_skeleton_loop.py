"""The actor/critic loop: the critic finds what is wrong, the actor fixes one thing a step, the loop stops."""

import numpy as np

from v2sf_data.synth import BODY_PLANS
from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_sim.assets.skeleton import choose_template, first_chain, offset
from v2sf_sim.assets.skeleton_loop import Critique, GeometricCritic, RuleActor, make_skeleton, run_loop

STATIONS = np.linspace(0, 1, 101)


def trout(length=0.15):
    plan = BODY_PLANS["brown_trout"]
    return BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS), length)


def test_a_good_first_chain_stops_at_once():
    profiles = trout()
    chain = first_chain(profiles, choose_template(4.5))
    result = run_loop(chain, profiles, RuleActor(), GeometricCritic())
    assert result.stopped_by == "score" and len(result.history) == 1 and result.history[0].score == 5
    assert result.history[0].feedback == ()


def test_the_critic_names_problems_and_the_actor_fixes_them():
    profiles = trout()
    chain = first_chain(profiles, choose_template(4.5))
    chain[2] = offset(chain[2], dy=0.004)     # off the centreline
    chain = chain[:4] + chain[5:]             # a gap of one bone (7% BL)
    critique = GeometricCritic().critique(chain, profiles)
    kinds = [kind for kind, _ in critique.problems]
    assert kinds[:2] == ["offset", "gap"] and critique.score == 3
    assert "bone 2 sits" in critique.feedback[0] and "between bones 3 and 4" in critique.feedback[1]
    result = run_loop(chain, profiles, RuleActor(), GeometricCritic())
    assert result.stopped_by == "score" and result.history[-1].score >= 4
    assert [c.score for c in result.history] == sorted(c.score for c in result.history)  # never worse
    assert 2 <= len(result.history) <= 7


class FlipFlopActor:
    """Proposes two flawed chains in turn: the loop must notice the 2-cycle."""

    def __init__(self, first, second):
        self.chains, self.steps = (first, second), 0

    def propose(self, bones, profiles, critique: Critique):
        self.steps += 1
        return self.chains[self.steps % 2]


def test_a_two_cycle_stops_the_loop():
    profiles = trout()
    chain = first_chain(profiles, choose_template(4.5))
    one, other = [chain[0], chain[1], chain[3]], [chain[0], chain[1], chain[4]]  # a gap and too short, each
    assert GeometricCritic().critique(one, profiles).score == GeometricCritic().critique(other, profiles).score == 3
    result = run_loop(one, profiles, FlipFlopActor(one, other), GeometricCritic())
    assert result.stopped_by == "cycle" and len(result.history) == 3


def test_the_loop_gives_up_after_six_iterations():
    class IdleActor:
        def propose(self, bones, profiles, critique):
            return [offset(b, dy=1e-4 * len(critique.feedback)) for b in bones]

    profiles = trout()
    chain = [offset(b, dy=0.01) for b in first_chain(profiles, choose_template(4.5))]
    result = run_loop(chain, profiles, IdleActor(), GeometricCritic())
    assert result.stopped_by in ("iterations", "score") and len(result.history) <= 7


def test_make_skeleton_passes_stage_one_for_every_species():
    for species, plan in BODY_PLANS.items():
        profiles = BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS), 0.1)
        skeleton = make_skeleton(profiles)
        assert skeleton.verification.passed, (species, skeleton.verification.failures)
        assert skeleton.loop.stopped_by == "score" and skeleton.template.bones <= len(skeleton.bones) <= 22
