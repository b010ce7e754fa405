% A small SEED long-term memory that translates without a warning.
:-op(500,xfy,.).
:-op(600,fx,-).
:-op(550,xfy,\).

% fetch a cup: go to it, then grasp it
schema(fetch\Cup, [
	[go\to(Cup), 0, ["TRUE"]],
	[grasp(Cup), 0.5, [Cup.reached, -gripper.busy]] ],
	[Cup.held],
	[] ).

schema(go\to(Obj), [], [Obj.reached], [] ).   % a concrete behaviour
schema(grasp(Obj), [], [Obj.held], [] ).
