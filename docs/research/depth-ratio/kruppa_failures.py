"""Kruppa-projected estimate in closed loop on the s = 1 cases where the
baseline failed (results_base_affine.csv), one line per case.
  python3 kruppa_failures.py"""
import csv, multiprocessing as mp
import closed_loop as CL
if __name__ == "__main__":
    fails = [int(r["case"]) for r in csv.DictReader(open("results_base_affine.csv"))
             if r["estimator"] == "baseline" and r["level"] == "1.0" and r["outcome"] != "ok"]
    cs = CL.cases(300, 1.0, 17, False)
    with mp.Pool(2) as pool:
        for i, o in zip(fails, pool.imap(CL.run, [cs[i] + ("kruppa", False) for i in fails])):
            print(f"case {i:3d}: kruppa {o[0]:7s} |t| {o[1]:.1e} m  rot {o[2]*57.2958:.2e} deg  frozen {o[3]}", flush=True)
