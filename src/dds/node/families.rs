//! The service families the node serves, each a [`Service`]: `~/reset` and each fleet
//! vehicle's `/<name>/reset` ([`ResetService`]), `~/step` ([`StepService`]), the six parameter
//! services ([`Params`]: answered at once from the [`ParamStore`]) and the Simulation
//! Interfaces services ([`SimService`]: `GetSimulatorFeatures` answered at once, the others by
//! the loop).

use crate::dds::link::{Reply, Request};
use crate::ros::msgs::{from_cdr, to_cdr, StepRequest, StepResponse, TriggerResponse};
use crate::ros::params::{ParamService, ParamStore};
use crate::ros::sim_interfaces::{SimRequest, SimResponse, SimService};

use super::calls::{Handled, Service};

/// `~/reset` (`vehicle` None: every vehicle) or vehicle `vehicle`'s `/<name>/reset`: the loop
/// puts it back to its initial state. The request (`std_srvs/Trigger`, empty) is not read.
pub(super) struct ResetService {
    pub vehicle: Option<usize>,
}

impl Service for ResetService {
    type Request = ();
    type Reply = TriggerResponse;

    fn name(&self) -> &str {
        "reset"
    }

    fn decode(&self, _: Vec<u8>) -> Result<(), String> {
        Ok(())
    }

    fn handle(&mut self, (): (), token: u64) -> Result<Handled<TriggerResponse>, String> {
        Ok(Handled::Later(Request::Reset {
            token,
            vehicle: self.vehicle,
        }))
    }

    fn reply_of(reply: Reply) -> Option<TriggerResponse> {
        matches!(reply, Reply::Reset { .. }).then(|| TriggerResponse {
            success: true,
            message: "reset to the initial state".into(),
        })
    }

    fn encode(reply: &TriggerResponse, cdr: &mut Vec<u8>) {
        to_cdr(reply, cdr);
    }
}

/// `~/step`: the loop advances the given number of ticks (when paused) and answers with the
/// tick reached.
pub(super) struct StepService;

impl Service for StepService {
    type Request = StepRequest;
    type Reply = StepResponse;

    fn name(&self) -> &str {
        "step"
    }

    fn decode(&self, cdr: Vec<u8>) -> Result<StepRequest, String> {
        from_cdr::<StepRequest>(&cdr).map_err(|e| e.to_string())
    }

    fn handle(&mut self, req: StepRequest, token: u64) -> Result<Handled<StepResponse>, String> {
        Ok(Handled::Later(Request::Step {
            token,
            ticks: req.ticks,
        }))
    }

    fn reply_of(reply: Reply) -> Option<StepResponse> {
        match reply {
            Reply::Step { success, tick, .. } => Some(StepResponse { success, tick }),
            _ => None,
        }
    }

    fn encode(reply: &StepResponse, cdr: &mut Vec<u8>) {
        to_cdr(reply, cdr);
    }
}

/// One of the parameter services, answered from `store`. The store reads each request and
/// writes its reply itself (`ParamStore::serve`): the request here is its CDR and the reply
/// the CDR the store wrote. Accepted changes go to the loop, which applies them at the next
/// tick.
pub(super) struct Params<'a> {
    pub service: ParamService,
    pub store: &'a mut ParamStore,
}

impl Service for Params<'_> {
    type Request = Vec<u8>;
    type Reply = Vec<u8>;

    fn name(&self) -> &str {
        self.service.name()
    }

    fn decode(&self, cdr: Vec<u8>) -> Result<Vec<u8>, String> {
        Ok(cdr)
    }

    fn handle(&mut self, req: Vec<u8>, _: u64) -> Result<Handled<Vec<u8>>, String> {
        let mut reply = Vec::new();
        let accepted = self
            .store
            .serve(self.service, &req, &mut reply)
            .map_err(|e| e.to_string())?;
        let news = (!accepted.is_empty()).then(|| {
            log::info!("parameters set: {}", changes_text(&accepted));
            Request::Parameters(accepted)
        });
        Ok(Handled::Now { reply, news })
    }

    fn reply_of(_: Reply) -> Option<Vec<u8>> {
        None
    }

    fn encode(reply: &Vec<u8>, cdr: &mut Vec<u8>) {
        cdr.extend_from_slice(reply);
    }
}

/// The Simulation Interfaces services: `GetSimulatorFeatures` is answered here, every other
/// request by the loop.
impl Service for SimService {
    type Request = SimRequest;
    type Reply = SimResponse;

    fn name(&self) -> &str {
        SimService::name(*self)
    }

    fn decode(&self, cdr: Vec<u8>) -> Result<SimRequest, String> {
        SimService::decode(*self, &cdr).map_err(|e| e.to_string())
    }

    fn handle(&mut self, req: SimRequest, token: u64) -> Result<Handled<SimResponse>, String> {
        Ok(if req == SimRequest::Features {
            Handled::Now {
                reply: SimResponse::features(),
                news: None,
            }
        } else {
            Handled::Later(Request::Sim { token, req })
        })
    }

    fn reply_of(reply: Reply) -> Option<SimResponse> {
        match reply {
            Reply::Sim { resp, .. } => Some(*resp),
            _ => None,
        }
    }

    fn encode(reply: &SimResponse, cdr: &mut Vec<u8>) {
        reply.to_cdr(cdr);
    }
}

/// `key=value, ...` for the log.
fn changes_text(changes: &[(String, crate::config::ParamValue)]) -> String {
    changes
        .iter()
        .map(|(k, v)| format!("{k}={v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, ParamValue};
    use crate::ros::msgs::Parameter;
    use crate::ros::params::{ListRequest, SetRequest};

    fn cdr<T: serde::Serialize>(m: &T) -> Vec<u8> {
        let mut b = Vec::new();
        to_cdr(m, &mut b);
        b
    }

    fn encoded<S: Service>(reply: &S::Reply) -> Vec<u8> {
        let mut b = Vec::new();
        S::encode(reply, &mut b);
        b
    }

    #[test]
    fn a_reset_goes_to_the_loop_and_its_reply_is_the_trigger_response() {
        let mut s = ResetService { vehicle: Some(2) };
        s.decode(vec![0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
        match s.handle((), 7) {
            Ok(Handled::Later(r)) => assert_eq!(
                r,
                Request::Reset {
                    token: 7,
                    vehicle: Some(2)
                }
            ),
            _ => panic!("a reset is the loop's"),
        }
        let reply = ResetService::reply_of(Reply::Reset { token: 7 }).unwrap();
        let want = TriggerResponse {
            success: true,
            message: "reset to the initial state".into(),
        };
        assert_eq!(encoded::<ResetService>(&reply), cdr(&want));
        let step = Reply::Step {
            token: 7,
            success: true,
            tick: 1,
        };
        assert!(ResetService::reply_of(step).is_none());
    }

    #[test]
    fn a_step_decodes_its_ticks_and_replies_with_the_tick_reached() {
        let mut s = StepService;
        let req = s.decode(cdr(&StepRequest { ticks: 5 })).unwrap();
        match s.handle(req, 3) {
            Ok(Handled::Later(r)) => assert_eq!(r, Request::Step { token: 3, ticks: 5 }),
            _ => panic!("a step is the loop's"),
        }
        assert!(s.decode(vec![0, 1, 0, 0, 9]).is_err());
        let reply = StepService::reply_of(Reply::Step {
            token: 3,
            success: false,
            tick: 42,
        })
        .unwrap();
        let want = StepResponse {
            success: false,
            tick: 42,
        };
        assert_eq!(encoded::<StepService>(&reply), cdr(&want));
        assert!(StepService::reply_of(Reply::Reset { token: 3 }).is_none());
    }

    #[test]
    fn parameters_are_answered_at_once_and_accepted_sets_go_to_the_loop() {
        let mut store = ParamStore::new(Config::default(), false);
        let list = cdr(&ListRequest::default());
        let mut want = Vec::new();
        ParamStore::new(Config::default(), false)
            .serve(ParamService::List, &list, &mut want)
            .unwrap();
        let mut p = Params {
            service: ParamService::List,
            store: &mut store,
        };
        let req = p.decode(list).unwrap();
        match p.handle(req, 1) {
            Ok(Handled::Now { reply, news: None }) => {
                assert_eq!(encoded::<Params>(&reply), want);
            }
            _ => panic!("a list is answered at once, with no news"),
        }
        let set = SetRequest {
            parameters: vec![Parameter {
                name: "command.timeout".into(),
                value: (&ParamValue::Double(0.2)).into(),
            }],
        };
        let mut p = Params {
            service: ParamService::Set,
            store: &mut store,
        };
        let req = p.decode(cdr(&set)).unwrap();
        match p.handle(req, 1) {
            Ok(Handled::Now {
                news: Some(Request::Parameters(changes)),
                ..
            }) => assert_eq!(
                changes,
                [("command.timeout".to_string(), ParamValue::Double(0.2))]
            ),
            _ => panic!("an accepted set is news for the loop"),
        }
        assert_eq!(store.config().command.timeout, 0.2);
        let mut p = Params {
            service: ParamService::Set,
            store: &mut store,
        };
        let bad = p.decode(vec![0, 1, 0, 0, 0xff]).unwrap();
        assert!(p.handle(bad, 1).is_err(), "an undecodable set is an error");
    }

    #[test]
    fn simulator_features_are_answered_here_and_the_rest_by_the_loop() {
        let mut f = SimService::GetSimulatorFeatures;
        let req = Service::decode(&f, vec![0, 1, 0, 0, 0]).unwrap();
        match f.handle(req, 1) {
            Ok(Handled::Now { reply, news: None }) => {
                let mut want = Vec::new();
                SimResponse::features().to_cdr(&mut want);
                assert_eq!(encoded::<SimService>(&reply), want);
            }
            _ => panic!("features are answered at once"),
        }
        let mut s = SimService::GetSimulationState;
        let req = Service::decode(&s, vec![0, 1, 0, 0, 0]).unwrap();
        match s.handle(req, 9) {
            Ok(Handled::Later(r)) => assert_eq!(
                r,
                Request::Sim {
                    token: 9,
                    req: SimRequest::GetState
                }
            ),
            _ => panic!("the state is the loop's"),
        }
    }
}
