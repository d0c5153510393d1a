#!/usr/bin/env python3
"""Covariance analysis of docs/vertical.md §7: the one-axis channel [psi_N, dv_E, bg0, bg1, ba0, ba1]
of the velocity-aided vertical filter (V5)-(V6), moored, 1 Hz velocity aiding, with its own
optimal gains; each error source propagated alone through the closed loop. Pure Python, no
dependencies; prints the tilt (arcsec) and the heading through (V8) at 60 deg (arcmin)."""
import math
def mat(n,m=None): m=m or n; return [[0.0]*m for _ in range(n)]
def mul(A,B): return [[sum(A[i][k]*B[k][j] for k in range(len(B))) for j in range(len(B[0]))] for i in range(len(A))]
def T(A): return [list(r) for r in zip(*A)]
def add(A,B): return [[A[i][j]+B[i][j] for j in range(len(A[0]))] for i in range(len(A))]
def sub(A,B): return [[A[i][j]-B[i][j] for j in range(len(A[0]))] for i in range(len(A))]
def eye(n): I=mat(n); [I[i].__setitem__(i,1.0) for i in range(n)]; return I
g=9.80665; D=math.pi/180; H=3600.0
grades={
 'mems':dict(bg0=20,bg1=3,arw=0.2,ba0=2000,ba1=50,vrw=0.06),
 'fog': dict(bg0=0.05,bg1=0.01,arw=0.005,ba0=100,ba1=10,vrw=0.01)}
tau_g=3600.0; tau_a=3600.0; dt=1.0  # measurement period, s
def run(gr, sv, hours=4, sources=None):
    p=grades[gr]
    s_bg0=p['bg0']*D/H; s_bg1=p['bg1']*D/H; qg=(p['arw']*D/60)**2
    s_ba0=p['ba0']*1e-6*g; s_ba1=p['ba1']*1e-6*g; qa=(p['vrw']/60)**2
    # x=[phi, dv, bg0, bg1, ba0, ba1]; phi'=bg0+bg1+wg ; dv'=g phi+ba0+ba1+wa (1D channel)
    n=6; F=mat(n); F[0][2]=F[0][3]=1; F[1][0]=g; F[1][4]=F[1][5]=1; F[3][3]=-1/tau_g; F[5][5]=-1/tau_a
    # discretize Phi = exp(F dt) by series
    Phi=eye(n); term=eye(n)
    for k in range(1,12):
        term=mul(term,[[F[i][j]*dt/k for j in range(n)] for i in range(n)]); Phi=add(Phi,term)
    def Qof(qg,qa,qbg1,qba1):
        Qc=mat(n); Qc[0][0]=qg; Qc[1][1]=qa; Qc[3][3]=qbg1; Qc[5][5]=qba1
        # Q ≈ Phi Qc Phi^T dt (first order, fine for dt << time constants... use trapezoid)
        return [[0.5*dt*(a+b) for a,b in zip(r1,r2)] for r1,r2 in zip(mul(mul(Phi,Qc),T(Phi)),Qc)]
    qbg1=2*s_bg1**2/tau_g; qba1=2*s_ba1**2/tau_a
    Q=Qof(qg,qa,qbg1,qba1)
    P0=mat(n); P0[0][0]=(1e-3)**2; P0[1][1]=0.1**2; P0[2][2]=s_bg0**2; P0[3][3]=s_bg1**2; P0[4][4]=s_ba0**2; P0[5][5]=s_ba1**2
    Hm=[[0,1,0,0,0,0]]; R=sv**2
    P=[r[:] for r in P0]; gains=[]
    steps=int(hours*3600/dt)
    for k in range(steps):
        P=add(mul(mul(Phi,P),T(Phi)),Q)
        S=P[1][1]+R; K=[[P[i][1]/S] for i in range(n)]
        IKH=sub(eye(n),mul(K,Hm))
        P=add(mul(mul(IKH,P),T(IKH)),mul(K,T(K)) if False else [[K[i][0]*K[j][0]*R for j in range(n)] for i in range(n)])
        gains.append(K)
    # per-source error covariances with the same gains
    src={}
    defs={'accel turn-on':('P0',4),'accel instability':('Q',(0,0,0,qba1),5),'VRW':('Q',(0,qa,0,0)),
          'gyro turn-on':('P0',2),'gyro instability':('Q',(0,0,qbg1,0),3),'ARW':('Q',(qg,0,0,0)),'velocity noise':('R',)}
    out={}
    for name,d in defs.items():
        Pj=mat(n)
        if d[0]=='P0': Pj[d[1]][d[1]]=P0[d[1]][d[1]]
        if name=='accel turn-on':
            # coarse leveling by the accelerometers starts the tilt at -b/g: correlated
            Pj[0][0]=P0[4][4]/g**2; Pj[0][4]=Pj[4][0]=-P0[4][4]/g
        if name=='accel instability': Pj[5][5]=s_ba1**2
        if name=='gyro instability': Pj[3][3]=s_bg1**2
        Qj=Qof(*d[1]) if d[0]=='Q' else mat(n)
        Rj=R if d[0]=='R' else 0.0
        rec={}
        for k in range(steps):
            Pj=add(mul(mul(Phi,Pj),T(Phi)),Qj)
            K=gains[k]; IKH=sub(eye(n),mul(K,Hm))
            Pj=add(mul(mul(IKH,Pj),T(IKH)),[[K[i][0]*K[j][0]*Rj for j in range(n)] for i in range(n)])
            if k+1 in (int(3600/dt), steps): rec[k+1]=math.sqrt(Pj[0][0])
        out[name]=rec
    return math.sqrt(P[0][0]), out, steps
for gr in ('mems','fog'):
  for sv in (0.05,):
    tot,out,steps=run(gr,sv)
    print(gr,'sigma_v',sv,'filter sigma_tilt(10h) arcsec',tot/ (D/3600))
    s2=0
    for name,rec in out.items():
        v=rec[steps]; s2+=v*v
        print('  %-18s tilt 1h %8.3f″ end %8.3f″   heading(tan60) end %7.3f′'%(name,rec[3600]/(D/3600),v/(D/3600),math.tan(60*D)*v/(D/60)))
    print('  rss tilt %.3f″ heading %.3f′'%(math.sqrt(s2)/(D/3600), math.tan(60*D)*math.sqrt(s2)/(D/60)))
