%% Long-term memory of a kitchen helper robot, written in SEED's format.
%% A sample for htnexec import-seed: every construct SEED's files use is here.

:-op(500,xfy,.).
:-op(600,fx,-).

% names as phrases: serve\tea\2
:-op(550,xfy,\).
:-op(500,xfy,*.*).
.(L, R, L *.* R).
:-op(500,fx,$).
:-dynamic schema/4.

% SEED's server predicates: the importer leaves them out
getSemantics(X):-
	yield([],_),
	schema(X,SemDef,_),
	yield(SemDef,_),!.

getGoal(X):-
	yield([],_),
	schema(X,_,Goal,_),
	yield(Goal,_),!.

/* A block comment,
   over two lines. */

%% ALIVE

% alive: loaded at start, it never ends
schema(alive, [
	[perception,0,["TRUE"]],
	%[gui,0,["TRUE"]],
	[serve\tea\2,0.5,[kitchen.request]] ],
	[],
	[] ).

%% TEA

% serve N cups: a soft sequence of three steps
schema(serve\tea\N, [
	[softSequence([boil(water), steep(N), pour(N)]),0,["TRUE"]] ],
	[tea.served],
	[] ).

schema(boil(X), [], [X.hot], [] ).
schema(steep(N), [], [steep(N).done], [] ).
schema(pour(N), [], [cups(N) >= 1.0], [] ).

% an older version, kept commented out
%schema(serve\tea, [
%	[boil(water),0,["TRUE"]] ],
%	[], [] ).

%% GRASPING

% pick Obj when the gripper is free and has not failed
schema(pick(Obj), [
	[approach(Obj),1,[gripper.free]],
	[close\gripper,0,[-gripper.failed, Obj.near]] ],
	[gripper.hold(Obj)],
	[] ).

schema(approach(Obj), [], [Obj.near], [] ).
schema(close\gripper, [], [gripper.closed], [] ).

% put a cup away: a hard sequence (its second argument names the instance)
schema(tidy(Cup), [
	[hardSequence([pick(Cup), place(Cup, shelf)], tidy.Cup), Cup.priority + 1, [Cup.seen]] ],
	[Cup.stored],
	[] ).

schema(place(Obj, Where), [], [on(Obj, Where)], [] ).

% the deprecated sequence list: $[...]
schema(wipe\table, $[
	[fetch(sponge),0,["TRUE"]],
	[scrub(table),0,[]],
	[rinse(sponge),0,[sink.free]] ],
	[table.clean],
	[] ).

schema(fetch(T), [], [T.held], [] ).
schema(scrub(S), [], [S.clean], [] ).
schema(rinse(T), [], [-T.dirty], [] ).

%% SENSORS

% comparisons between facts of the world
schema(check\sensor\X, [
	[calibrate(X),0,[val1(X) >= 1.0, val2(X) < -1.0, bool1(X), val3(X) == val4(X)]] ],
	[X.calibrated],
	[] ).

schema(calibrate(S), [], [S.calibrated], [] ).

% the older three-argument form: no regulations
schema(wait\for\guest, [[perception,0,[]]], [guest.arrived]).

%% COMPETITION

% the light's colour is settled by a competition
schema(choose\light, [
	[solve(light.color,string,1),0,["TRUE"]],
	[compete(light.color,string,green,0.1),0.1,[light.ok]],
	[compete(light.color,string,red,0.1),0.2,[-light.ok]] ],
	[],
	[light] ).

schema(compete(_,string,X,_), [], [], [color(X)] ).

% quit: forget alive
schema(quit, [[forget(alive),0,["TRUE"]]], [], [] ).

%% NAMES

% two SEED names that read the same: clean\Obj and clean(Obj)
schema(clean\Obj, [[scrub(Obj),0,["TRUE"]]], [Obj.clean], [] ).
schema(clean(Obj), [[rinse(Obj),0,["TRUE"]]], [-Obj.dirty], [] ).

% show/1 is defined for one mode only: which schema show(M) names depends on M
schema(show(less), [], [display.less], [] ).
schema(report(M), [[show(M),0,["TRUE"]]], [M.reported], [] ).

% a behaviour given by a variable
schema(once(Task), [[hardSequence([Task, forget(once(Task))]),0,["TRUE"]]], [], [] ).

%% PROLOG THE IMPORTER LEAVES OUT

inverse(pick(Obj), place(Obj, shelf)).
inverse(place(Obj, shelf), pick(Obj)).
schema(-S, Sub, Goal, Reg) :- inverse(S, I), schema(I, Sub, Goal, Reg).
